// The rounds chart's series: time lasted against labeled minutes, one point per round for its
// model and one for behavioral cloning trained on the same snapshot (backend/api/routes/rounds.py).
import type { components } from "../../api/schema";

export type Round = components["schemas"]["RoundPublic"];

export interface RoundSeries {
  /** Labeled minutes each round trained on, ascending (x). */
  minutes: number[];
  model: (number | null)[];
  bc: (number | null)[];
  /** Round number of each x, for the tooltip and the table. */
  numbers: number[];
}

export function roundSeries(rounds: Round[]): RoundSeries {
  const rows = rounds
    .filter((r) => r.labeled_minutes !== null && r.model?.time_lasted_s)
    .sort((a, b) => (a.labeled_minutes ?? 0) - (b.labeled_minutes ?? 0) || a.number - b.number);
  return {
    minutes: rows.map((r) => r.labeled_minutes ?? 0),
    model: rows.map((r) => r.model?.time_lasted_s?.mean ?? null),
    bc: rows.map((r) => r.bc?.time_lasted_s?.mean ?? null),
    numbers: rows.map((r) => r.number),
  };
}

/** The y axis from 0 s (a time lasted near 3.1 s looked like no time at all on an axis that
 * started there) to a little above the longest. */
export function timeRange(s: RoundSeries): [number, number] {
  const values = [...s.model, ...s.bc].filter((v): v is number => v !== null && Number.isFinite(v));
  return [0, Math.max(1, ...values) * 1.1];
}
