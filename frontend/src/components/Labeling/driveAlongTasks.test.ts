import { describe, expect, it } from "vitest";
import type { components } from "../../api/schema";
import { taskTitle } from "./DriveAlongTasks";

type Task = components["schemas"]["DriveAlongTaskPublic"];

const task: Task = {
  id: 3,
  project_id: 1,
  project: "P",
  round_id: 2,
  round: 1,
  round_status: "running",
  user_id: 5,
  username: "ann",
  intervener: null,
  model_id: 7,
  model_name: null,
  track: "paper-like",
  seed: 4242,
  minutes: 2,
  driven_s: 0,
  remaining_s: 120,
  drive_ids: [],
  completed_at: null,
  created_at: "2026-12-22T09:00:00Z",
  url: "/drive?project=1&model=7&track=paper-like&seed=4242&task=3",
};

describe("a drive-along task in the queue", () => {
  it("says what it asks: the model, the track and the minutes", () => {
    expect(taskTitle(task)).toBe("Drive along with model 7, track paper-like #4242, 2 minutes");
    expect(taskTitle({ ...task, model_name: "round 1: smoke" })).toBe(
      "Drive along with model 7 (round 1: smoke), track paper-like #4242, 2 minutes",
    );
  });
});
