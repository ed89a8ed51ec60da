// Pure helpers behind the dashboard's charts: no DOM, no uPlot, so vitest covers them.

/** One value per bin: a histogram split into a negative and a positive series (null elsewhere). */
export function histogramSeries(edges: number[], counts: number[]) {
  const centers = counts.map((_, i) => ((edges[i] ?? 0) + (edges[i + 1] ?? 0)) / 2);
  const negative = counts.map((c, i) => ((centers[i] ?? 0) < 0 ? c : null));
  const positive = counts.map((c, i) => ((centers[i] ?? 0) >= 0 ? c : null));
  return { centers, negative, positive };
}

export interface Spread {
  mean: number;
  std: number;
  min: number;
  max: number;
  n: number;
}

/** Whisker ends of an error bar: min-max (the paper's bars over runs) or mean ± std. */
export function whisker(s: Spread, kind: "minmax" | "std"): [number, number] {
  return kind === "minmax" ? [s.min, s.max] : [s.mean - s.std, s.mean + s.std];
}

/** Calendar days (UTC, YYYY-MM-DD) from the first to the last date, inclusive. */
export function dayRange(dates: Date[]): string[] {
  if (!dates.length) return [];
  const times = dates.map((d) => Date.UTC(d.getUTCFullYear(), d.getUTCMonth(), d.getUTCDate()));
  const first = Math.min(...times);
  const last = Math.max(...times);
  const out: string[] = [];
  for (let t = first; t <= last; t += 86_400_000) out.push(new Date(t).toISOString().slice(0, 10));
  return out;
}

export interface SessionLike {
  username: string;
  start: string;
  labeled_minutes: number;
}

/** Labeled minutes per annotator per day: the "sessions over time" chart's series. */
export function minutesPerDay(sessions: SessionLike[]): {
  days: string[];
  users: string[];
  minutes: number[][];
} {
  const days = dayRange(sessions.map((s) => new Date(s.start)));
  const users = [...new Set(sessions.map((s) => s.username))].sort();
  const minutes = users.map(() => days.map(() => 0));
  for (const s of sessions) {
    const d = days.indexOf(new Date(s.start).toISOString().slice(0, 10));
    const u = users.indexOf(s.username);
    const row = minutes[u];
    if (row && d >= 0) row[d] = (row[d] ?? 0) + s.labeled_minutes;
  }
  return { days, users, minutes };
}

export interface MetricRow {
  kind: string;
  step: number;
  metrics: Record<string, unknown>;
}

/** Aligned series (x = optimizer step) for a training curve: step rows and epoch rows share the
 * x axis, each series null where its row kind has no value. */
export function curveSeries(rows: MetricRow[], keys: { key: string; kind: "step" | "epoch" }[]) {
  const steps = [...new Set(rows.map((r) => r.step))].sort((a, b) => a - b);
  const index = new Map(steps.map((s, i) => [s, i]));
  const series = keys.map(() => steps.map((): number | null => null));
  for (const r of rows) {
    keys.forEach(({ key, kind }, k) => {
      const v = r.metrics[key];
      const i = index.get(r.step);
      const line = series[k];
      if (r.kind === kind && typeof v === "number" && Number.isFinite(v) && i !== undefined && line)
        line[i] = v;
    });
  }
  return { steps, series };
}

/** A share as a percentage, rounded to nearest; a share short of whole never reads as whole
 * (1199 of 1200 frames is "99%", not "100%", beside "Only … labeled, complete anyway?"). */
export function pct(x: number | null | undefined, digits = 0): string {
  if (x === null || x === undefined || Number.isNaN(x)) return "–";
  const whole = (100).toFixed(digits);
  const text = (x * 100).toFixed(digits);
  return x < 1 && text === whole ? `${(100 - 10 ** -digits).toFixed(digits)}%` : `${text}%`;
}

/** ``part`` of ``whole`` as a percentage, by pct's one rounding rule: the labeling queue and
 * the Dashboard show the same pass alike ("7%" in both, not "6 %" in one). */
export function share(part: number, whole: number): string {
  return pct(part / Math.max(1, whole));
}

export function num(x: number | null | undefined, digits = 2): string {
  return x === null || x === undefined || Number.isNaN(x) ? "–" : x.toFixed(digits);
}

/** "3 s", "4 min", "2.5 h" for an ETA or a duration in seconds. */
export function duration(s: number | null | undefined): string {
  if (s === null || s === undefined || !Number.isFinite(s)) return "–";
  if (s < 90) return `${Math.round(s)} s`;
  if (s < 5400) return `${Math.round(s / 60)} min`;
  return `${(s / 3600).toFixed(1)} h`;
}

export const PALETTE = ["#1d5fd1", "#d1461d", "#1f7a3d", "#8a3ffc", "#b28600", "#007d79", "#9f1853"];
