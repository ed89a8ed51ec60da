import { num } from "../../lib/charts";

/** Evaluations on a snapshot's recorded drives instead of a simulator (backseat.recorded_eval). */
export const RECORDED = ["offline", "replay"] as const;
export type RecordedKind = (typeof RECORDED)[number];

export function isRecorded(simulator: string): simulator is RecordedKind {
  return (RECORDED as readonly string[]).includes(simulator);
}

export interface Column {
  key: string;
  label: string;
  /** How the value reads in a cell. */
  format: (v: number | undefined) => string;
  /** What it measures, for the column's tooltip. */
  help: string;
}

const deg = (v: number | undefined) => (v === undefined || !Number.isFinite(v) ? "–" : `${num(v, 2)}°`);
const pct = (v: number | undefined, scale = 1) =>
  v === undefined || !Number.isFinite(v) ? "–" : `${num(v * scale, 1)} %`;

/** The columns of each kind, in the order the leaderboard and the model page show them; the
 * first is what the leaderboard ranks by (the server's RECORDED_RANK). */
export const COLUMNS: Record<RecordedKind, Column[]> = {
  offline: [
    {
      key: "mae_target_deg",
      label: "MAE vs θ + c",
      format: deg,
      help: "mean error against the steering the annotators asked for, every frame",
    },
    {
      key: "rmse_target_deg",
      label: "RMSE vs θ + c",
      format: deg,
      help: "root mean square error against θ + c",
    },
    {
      key: "mae_recorded_deg",
      label: "MAE vs θ (f > 0)",
      format: deg,
      help: "mean error against the recorded steering where the driver did fine",
    },
    {
      key: "toward_correction_share",
      label: "Toward c",
      format: (v) => pct(v, 100),
      help: "on corrected frames, the share steered from θ toward the correction's side",
    },
    {
      key: "smoothness_deg_s",
      label: "Smoothness",
      format: (v) => (v === undefined ? "–" : `${num(v, 1)}°/s`),
      help: "mean |Δθ| per second of the prediction",
    },
    {
      key: "human_smoothness_deg_s",
      label: "Human's",
      format: (v) => (v === undefined ? "–" : `${num(v, 1)}°/s`),
      help: "the same of the recorded steering",
    },
    { key: "frames", label: "Frames", format: (v) => num(v, 0), help: "labeled frames evaluated" },
  ],
  replay: [
    {
      key: "autonomy_pct",
      label: "Autonomy",
      format: (v) => pct(v),
      help: "DAVE-2: 1 − interventions · 6 s / elapsed s",
    },
    {
      key: "interventions_per_km",
      label: "Interventions / km",
      format: (v) => num(v, 1),
      help: "takeovers when the car passed 1 m from the recorded path",
    },
    {
      key: "mean_abs_offset_m",
      label: "Mean |offset|",
      format: (v) => (v === undefined ? "–" : `${num(v, 2)} m`),
      help: "mean distance from the recorded path",
    },
    {
      key: "uncovered_share",
      label: "Uncovered view",
      format: (v) => pct(v, 100),
      help: "share of the synthesized views the recorded frames did not cover (edge-filled)",
    },
    { key: "elapsed_s", label: "Driven (s)", format: (v) => num(v, 0), help: "recorded time replayed" },
  ],
};

/** What a kind measures, for the table's caption. */
export const MEANS: Record<RecordedKind, string> = {
  offline:
    "How the model steers on labeled frames it did not train on, against the recorded steering and the steering the annotators asked for. It measures agreement with people, not driving.",
  replay:
    "DAVE-2's closed loop on the recorded drives: the view at the car's offset is synthesized from each frame, the model steers, and a takeover is counted at 1 m from the recorded path. Trust its ranking more than its figures.",
};
