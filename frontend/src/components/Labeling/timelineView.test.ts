import { describe, expect, it } from "vitest";
import { clampView, follow, frameAt, MIN_SPAN, pan, whole, xOf, zoomAt } from "./timelineView";

describe("timeline view", () => {
  it("zooms around the frame under the pointer and back out to the whole drive", () => {
    const v = zoomAt(whole(1001), 1001, 0.5, 250);
    expect(v.end - v.start).toBe(500);
    expect(xOf(v, 250, 800)).toBeCloseTo(xOf(whole(1001), 250, 800), 0); // the anchor stays put
    expect(zoomAt(v, 1001, 4, 250)).toEqual({ start: 0, end: 1000 });
  });

  it("never zooms past MIN_SPAN frames nor pans out of the drive", () => {
    let v = whole(1000);
    for (let i = 0; i < 20; i++) v = zoomAt(v, 1000, 0.5, 990);
    expect(v.end - v.start).toBe(MIN_SPAN);
    expect(v.start <= 990 && 990 <= v.end).toBe(true);
    expect(pan(v, 1000, 50)).toEqual({ start: 999 - MIN_SPAN, end: 999 });
    expect(pan(v, 1000, -5000)).toEqual({ start: 0, end: MIN_SPAN });
    expect(clampView({ start: 5, end: 7 }, 10)).toEqual({ start: 0, end: 9 }); // shorter than MIN_SPAN
  });

  it("maps x to frames within the view and follows the playhead out of it", () => {
    const v = { start: 100, end: 200 };
    expect(frameAt(v, 0, 500)).toBe(100);
    expect(frameAt(v, 250, 500)).toBe(150);
    expect(frameAt(v, 900, 500)).toBe(200);
    expect(follow(v, 1000, 150)).toBe(v);
    const moved = follow(v, 1000, 260);
    expect(moved.start).toBeLessThanOrEqual(260);
    expect(moved.end).toBeGreaterThanOrEqual(260);
    expect(moved.end - moved.start).toBe(100);
  });
});
