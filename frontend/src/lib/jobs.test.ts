import { describe, expect, it } from "vitest";
import { duration } from "./charts";
import { etaSeconds } from "./jobs";

describe("job ETA", () => {
  it("is the running job's estimate, the same in the jobs table and on its page", () => {
    expect(duration(etaSeconds({ status: "running", progress: 0.4, eta_s: 540 }))).toBe("9 min");
  });

  it("never says 0 s while work remains, nor anything for a job that is not running", () => {
    expect(duration(etaSeconds({ status: "running", progress: 0.5, eta_s: 0 }))).toBe("–");
    expect(etaSeconds({ status: "running", progress: 0.1, eta_s: null })).toBeNull();
    expect(etaSeconds({ status: "queued", progress: 0, eta_s: 30 })).toBeNull();
    expect(etaSeconds({ status: "succeeded", progress: 1, eta_s: 0 })).toBeNull();
  });
});
