import { describe, expect, it } from "vitest";
import { type Round, roundSeries, timeRange } from "./roundsChart";

const lasted = (mean: number) => ({ mean, std: 0, min: mean, max: mean });
function round(number: number, minutes: number | null, model?: number, bc?: number): Round {
  const m = (v?: number) =>
    v === undefined
      ? null
      : {
          job_id: number,
          status: "succeeded",
          model_id: number,
          evaluation_id: number,
          time_lasted_s: lasted(v),
        };
  return {
    id: number,
    project_id: 1,
    number,
    status: "succeeded",
    step: "done",
    message: "",
    spec: {},
    snapshot_id: number,
    labeled_minutes: minutes,
    model: m(model),
    bc: m(bc),
    drive_ids: [],
    interventions: 0,
    engaged_share: null,
    created_at: "2026-12-18T00:00:00Z",
    finished_at: null,
  };
}

describe("roundSeries", () => {
  it("plots evaluated rounds by labeled minutes, BC beside each", () => {
    const s = roundSeries([round(2, 12, 80, 40), round(1, 10, 30, 25), round(3, 14)]);
    expect(s.minutes).toEqual([10, 12]);
    expect(s.numbers).toEqual([1, 2]);
    expect(s.model).toEqual([30, 80]);
    expect(s.bc).toEqual([25, 40]);
  });
  it("leaves BC out where the round trained none", () => {
    expect(roundSeries([round(1, 10, 30)]).bc).toEqual([null]);
  });
});

describe("rounds chart axis", () => {
  it("starts the time lasted at 0 s", () => {
    const s = roundSeries([round(1, 2, 3.1, 3.4), round(2, 5, 4.0, 3.2)]);
    expect(timeRange(s)[0]).toBe(0);
    expect(timeRange(s)[1]).toBeCloseTo(4.4);
  });
});
