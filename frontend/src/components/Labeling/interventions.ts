// Interventions of a drive the car's pilot drove (backseat/interventions.py): the frames
// where the person took over, kept in the drive's meta as [start, end) spans. Drawn as a
// marker strip on the labeling timeline.
import { type View, xOf } from "./timelineView";

export type Span = [number, number];

/** The drive meta's spans, or [] for a drive without any (a person's drive, a rollout). */
export function interventionSpans(meta: unknown, nFrames: number): Span[] {
  const entry = (meta as { interventions?: { spans?: unknown } } | null)?.interventions;
  const spans = entry?.spans;
  if (!Array.isArray(spans)) return [];
  const out: Span[] = [];
  for (const s of spans) {
    if (!Array.isArray(s) || s.length !== 2) continue;
    const [a, b] = s as unknown[];
    if (typeof a !== "number" || typeof b !== "number" || !(b > a)) continue;
    out.push([Math.max(0, a), Math.min(nFrames, b)]);
  }
  return out;
}

/** Left and width (fractions of the timeline) of each span that shows in `view`. */
export function markersInView(spans: Span[], view: View): { left: number; width: number }[] {
  const out: { left: number; width: number }[] = [];
  for (const [a, b] of spans) {
    if (b - 1 < view.start || a > view.end) continue;
    const left = Math.max(0, xOf(view, a, 1));
    const right = Math.min(1, xOf(view, b - 1, 1));
    out.push({ left, width: Math.max(0.004, right - left) });
  }
  return out;
}
