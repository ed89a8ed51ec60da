import { describe, expect, it } from "vitest";
import type { Round } from "./roundsChart";
import { taskLine } from "./RoundsTable";

type Task = NonNullable<Round["tasks"]>[number];

const task: Task = {
  id: 1,
  project_id: 1,
  project: "P",
  round_id: 1,
  round: 1,
  round_status: "running",
  user_id: 4,
  username: "ann",
  intervener: null,
  model_id: 2,
  model_name: "m",
  track: "easy",
  seed: 3,
  minutes: 2,
  driven_s: 45,
  remaining_s: 75,
  drive_ids: [9],
  completed_at: null,
  created_at: "2026-12-22T09:00:00Z",
  url: "/drive?project=1&model=2&track=easy&seed=3&task=1",
};

describe("a live round's task line", () => {
  it("says who drives it and how far they are", () => {
    expect(taskLine(task)).toBe("ann: 0.8 of 2.0 min");
    expect(taskLine({ ...task, completed_at: "2026-12-22T09:05:00Z" })).toBe("ann: done");
    expect(taskLine({ ...task, user_id: null, username: null, intervener: "prompt" })).toBe(
      "the prompt intervener: 0.8 of 2.0 min",
    );
  });
});
