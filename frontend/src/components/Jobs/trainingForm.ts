// The training form's values: built from the fields GET /api/training-options serves, and
// turned into the job's config (plain functions, no component state).
import type { components } from "../../api/schema";

export type Options = components["schemas"]["TrainingOptionsPublic"];
export type FieldSpec = components["schemas"]["TrainingFieldPublic"];

/** Config fields with their own place in the form; the rest are the loss's hyperparameters or
 * "More settings". */
export const MAIN = ["loss", "net", "lr", "epochs", "batch_size", "alpha", "threshold", "seed"] as const;
export const HIDDEN = new Set(["device", "fnet_angles_deg"]);
const LABELS: Record<string, string> = {
  loss: "Loss",
  net: "Network",
  lr: "Learning rate",
  epochs: "Epochs",
  batch_size: "Batch size",
  alpha: "α (negatives)",
  threshold: "Threshold f to its sign",
  seed: "Seed",
};
export const label = (name: string) => LABELS[name] ?? name.replace(/_/g, " ");

export type Values = Record<string, string | boolean>;

export function initialValues(fields: FieldSpec[]): Values {
  const out: Values = {};
  for (const f of fields) {
    if (f.kind === "boolean") out[f.name] = Boolean(f.default);
    else if (f.kind !== "list")
      out[f.name] = f.default === null || f.default === undefined ? "" : String(f.default);
  }
  return out;
}

/** The form's values as the request's config: numbers parsed, empty optional fields null,
 * empty required ones left out (the server's default). */
export function toConfig(fields: FieldSpec[], values: Values): Record<string, unknown> {
  const out: Record<string, unknown> = {};
  for (const f of fields) {
    if (!(f.name in values) || HIDDEN.has(f.name)) continue;
    const v = values[f.name];
    if (f.kind === "boolean") out[f.name] = Boolean(v);
    else if (v === "") {
      if (f.optional) out[f.name] = null;
    } else out[f.name] = f.kind === "number" || f.kind === "integer" ? Number(v) : v;
  }
  return out;
}

export const list = (s: string) =>
  s
    .split(",")
    .map((x) => x.trim())
    .filter(Boolean)
    .map(Number);

/** The form's state a preset sets: its config over `base`, its max frames and evaluation. */
export function presetState(opts: Options, presetName: string, base?: Values) {
  const p = opts.presets.find((x) => x.name === presetName);
  if (!p) return null;
  const values: Values = { ...(base ?? initialValues(opts.fields)) };
  for (const [k, v] of Object.entries(p.config)) {
    if (k === "max_frames") continue;
    values[k] = typeof v === "boolean" ? v : v === null ? "" : String(v);
  }
  return {
    values,
    maxFrames: p.config["max_frames"] !== undefined ? String(p.config["max_frames"]) : "",
    trials: String(p.evaluate["trials"] ?? 8),
    maxSeconds: p.evaluate["max_seconds"] ? String(p.evaluate["max_seconds"]) : "",
  };
}

/** A grid's axes as typed (comma-separated numbers), and whether the form queues one. */
export interface Grid {
  on: boolean;
  seeds: string;
  alphas: string;
  lrs: string;
}

/** How many jobs the form queues: every combination of the grid's axes, else one. */
export const gridSize = (grid: Grid) =>
  grid.on
    ? Math.max(1, list(grid.seeds).length) *
      Math.max(1, list(grid.alphas).length) *
      Math.max(1, list(grid.lrs).length)
    : 1;
