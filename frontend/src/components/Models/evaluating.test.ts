import { describe, expect, it } from "vitest";
import { evaluatingText } from "./evaluating";

describe("evaluatingText", () => {
  it("says how far a running evaluation is and how long is left", () => {
    expect(evaluatingText({ status: "running", trials: 8, trials_done: 3, progress: 0.42, eta_s: 150 })).toBe(
      "evaluating 3/8 trials, 42% driven, ETA 3 min",
    );
  });
  it("says a queued evaluation waits, with no ETA", () => {
    expect(evaluatingText({ status: "queued", trials: 8, trials_done: 0, progress: 0, eta_s: null })).toBe(
      "queued: 8 trials, waiting for a worker",
    );
    expect(evaluatingText({ status: "running", trials: 1, trials_done: 0, progress: 0, eta_s: null })).toBe(
      "evaluating 0/1 trials, 0% driven",
    );
  });
});
