import { describe, expect, it } from "vitest";
import { interventionSpans, markersInView } from "./interventions";

describe("interventions on the timeline", () => {
  it("reads the spans the server keeps in the drive's meta, and nothing from a drive without", () => {
    const meta = {
      interventions: {
        spans: [
          [0, 4],
          [10, 13],
        ],
        count: 2,
        engaged_share: 0.65,
      },
    };
    expect(interventionSpans(meta, 20)).toEqual([
      [0, 4],
      [10, 13],
    ]);
    expect(interventionSpans({}, 20)).toEqual([]);
    expect(interventionSpans(null, 20)).toEqual([]);
    expect(interventionSpans({ interventions: { spans: [[3, 3], "x", [5, 99]] } }, 20)).toEqual([[5, 20]]);
  });

  it("places a marker per takeover where its frames are, only those in view", () => {
    const spans: [number, number][] = [
      [0, 4],
      [10, 13],
    ];
    const whole = markersInView(spans, { start: 0, end: 20 });
    expect(whole).toHaveLength(2);
    expect(whole[1]?.left).toBeCloseTo(0.5);
    expect(whole[1]?.width).toBeCloseTo(0.1);
    expect(markersInView(spans, { start: 5, end: 9 })).toEqual([]);
  });
});
