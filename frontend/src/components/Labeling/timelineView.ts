// The timeline's zoom: which frames [start, end] it shows across its width. Pure, so the
// zoom, pan and hover arithmetic is tested apart from the canvas (timelineView.test.ts).

export interface View {
  start: number;
  end: number;
}

/** The narrowest view: this many frames across the timeline. */
export const MIN_SPAN = 20;

export function whole(nFrames: number): View {
  return { start: 0, end: Math.max(0, nFrames - 1) };
}

/** Clamped into the drive, at least MIN_SPAN frames wide (or the whole drive if shorter). */
export function clampView(v: View, nFrames: number): View {
  const last = Math.max(0, nFrames - 1);
  const span = Math.min(last, Math.max(MIN_SPAN, Math.round(v.end - v.start)));
  let start = Math.round(v.start);
  start = Math.min(Math.max(0, start), last - span);
  return { start, end: start + span };
}

/** Zoom by `factor` (< 1 zooms in) keeping `anchor` (a frame) where it is on screen. */
export function zoomAt(v: View, nFrames: number, factor: number, anchor: number): View {
  const span = v.end - v.start;
  const next = Math.max(MIN_SPAN, span * factor);
  const w = span > 0 ? (anchor - v.start) / span : 0.5;
  return clampView({ start: anchor - w * next, end: anchor - w * next + next }, nFrames);
}

/** Shift by `frames` (negative: earlier). */
export function pan(v: View, nFrames: number, frames: number): View {
  return clampView({ start: v.start + frames, end: v.end + frames }, nFrames);
}

/** x (CSS px from the left edge) of `frame` in a `width` px timeline showing `v`. */
export function xOf(v: View, frame: number, width: number): number {
  return ((frame - v.start) / Math.max(1, v.end - v.start)) * width;
}

/** The frame under x, rounded and clamped to the view. */
export function frameAt(v: View, x: number, width: number): number {
  const f = Math.round(v.start + (x / Math.max(1, width)) * (v.end - v.start));
  return Math.min(v.end, Math.max(v.start, f));
}

/** The view moved just enough to show `frame` (playback running past its edge), or `v`. */
export function follow(v: View, nFrames: number, frame: number): View {
  if (frame >= v.start && frame <= v.end) return v;
  const span = v.end - v.start;
  return clampView({ start: frame - span * 0.1, end: frame - span * 0.1 + span }, nFrames);
}
