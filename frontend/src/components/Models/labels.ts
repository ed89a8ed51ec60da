import { num } from "../../lib/charts";

/** A short name for a training configuration: "scalar α=1 lr=1e-5" or "BC lr=1e-5". */
export function configLabel(cfg: Record<string, unknown>): string {
  const lr = typeof cfg.lr === "number" ? cfg.lr.toExponential(0).replace("e-", "e-") : "?";
  if (cfg.threshold && cfg.alpha === 0) return `BC lr=${lr}`;
  const th = cfg.threshold ? " thr" : "";
  return `${String(cfg.loss ?? "?")}${th} α=${String(cfg.alpha ?? "?")} lr=${lr}`;
}

export function meanStd(s: { mean: number; std: number } | null | undefined, digits = 1): string {
  return s ? `${num(s.mean, digits)} ± ${num(s.std, digits)}` : "–";
}
