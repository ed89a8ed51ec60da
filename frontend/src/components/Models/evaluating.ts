// What a model under evaluation shows until its results are in: how far it is and how
// long is left (the worker's estimate), in one line for the leaderboard and the job page.
import { duration, pct } from "../../lib/charts";

export interface EvaluationProgress {
  status: string;
  trials: number;
  trials_done: number;
  progress: number;
  eta_s: number | null;
}

export function evaluatingText(e: EvaluationProgress): string {
  if (e.status === "queued")
    return `queued: ${e.trials} trial${e.trials === 1 ? "" : "s"}, waiting for a worker`;
  const eta = e.eta_s !== null && e.eta_s !== undefined ? `, ETA ${duration(e.eta_s)}` : "";
  return `evaluating ${e.trials_done}/${e.trials} trials, ${pct(e.progress)} driven${eta}`;
}
