import { describe, expect, it } from "vitest";
import {
  curveSeries,
  dayRange,
  duration,
  histogramSeries,
  minutesPerDay,
  pct,
  share,
  whisker,
} from "./charts";

describe("charts helpers", () => {
  it("rounds a share of frames one way everywhere (13 of 200 frames: 7%, as the Dashboard's 0.065)", () => {
    expect(share(13, 200)).toBe("7%");
    expect(share(13, 200)).toBe(pct(13 / 200));
    expect(share(0, 0)).toBe("0%");
    expect(share(1199, 1200)).toBe("99%");
    expect(pct(0.99999, 1)).toBe("99.9%");
    expect(share(1200, 1200)).toBe("100%");
  });

  it("splits a histogram at zero", () => {
    const h = histogramSeries([-1, -0.5, 0, 0.5, 1], [1, 2, 3, 4]);
    expect(h.centers).toEqual([-0.75, -0.25, 0.25, 0.75]);
    expect(h.negative).toEqual([1, 2, null, null]);
    expect(h.positive).toEqual([null, null, 3, 4]);
  });

  it("draws whiskers from min-max or std", () => {
    const s = { mean: 113.4, std: 5, min: 106.1, max: 128, n: 3 };
    expect(whisker(s, "minmax")).toEqual([106.1, 128]);
    expect(whisker(s, "std")).toEqual([108.4, 118.4]);
  });

  it("sums labeled minutes per annotator per day, with empty days kept", () => {
    const days = dayRange([new Date("2024-03-01T23:00:00Z"), new Date("2024-03-03T01:00:00Z")]);
    expect(days).toEqual(["2024-03-01", "2024-03-02", "2024-03-03"]);
    const m = minutesPerDay([
      { username: "b", start: "2024-03-01T10:00:00Z", labeled_minutes: 2 },
      { username: "a", start: "2024-03-01T11:00:00Z", labeled_minutes: 1 },
      { username: "a", start: "2024-03-03T09:00:00Z", labeled_minutes: 4 },
      { username: "a", start: "2024-03-03T12:00:00Z", labeled_minutes: 0.5 },
    ]);
    expect(m.users).toEqual(["a", "b"]);
    expect(m.minutes).toEqual([
      [1, 0, 4.5],
      [2, 0, 0],
    ]);
  });

  it("aligns step and epoch rows on one step axis", () => {
    const { steps, series } = curveSeries(
      [
        { kind: "step", step: 1, metrics: { train_loss: 0.5 } },
        { kind: "step", step: 2, metrics: { train_loss: 0.4 } },
        { kind: "epoch", step: 2, metrics: { val_loss: 0.45, train_loss: 0.41 } },
        { kind: "step", step: 3, metrics: { train_loss: Number.NaN } },
      ],
      [
        { key: "train_loss", kind: "step" },
        { key: "val_loss", kind: "epoch" },
      ],
    );
    expect(steps).toEqual([1, 2, 3]);
    expect(series).toEqual([
      [0.5, 0.4, null],
      [null, 0.45, null],
    ]);
  });

  it("formats", () => {
    expect(pct(0.256)).toBe("26%");
    expect(pct(null)).toBe("–");
    expect(duration(42)).toBe("42 s");
    expect(duration(600)).toBe("10 min");
  });
});
