import { describe, expect, it } from "vitest";
import { assignStep } from "./steps";

describe("Overview steps", () => {
  it("ticks Assign drives once a drive is assigned, saying how many", () => {
    expect(assignStep([]).done).toBe(false);
    expect(assignStep([{ n_assigned: 0 }, { n_assigned: 0 }])).toEqual({
      done: false,
      text: "Assign drives to annotators (k per drive to measure agreement).",
    });
    expect(assignStep([{ n_assigned: 2 }, { n_assigned: 0 }])).toEqual({
      done: true,
      text: "1 of 2 drives assigned to annotators.",
    });
    expect(assignStep([{ n_assigned: 1 }]).text).toBe("1 of 1 drive assigned to annotators.");
  });
});
