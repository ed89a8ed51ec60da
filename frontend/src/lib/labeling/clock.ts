// The playback clock: which frame is on screen at a given wall-clock instant.
// Pure (the caller passes `now`, e.g. the requestAnimationFrame timestamp), so
// tests drive it with made-up times.

export const SPEEDS = [0.25, 0.5, 0.75, 1, 1.25, 1.5, 2] as const;

/** Index of the last frame whose timestamp is <= `t` (frame 0 before the start). */
export function frameAtTime(times: ArrayLike<number>, t: number): number {
  let lo = 0;
  let hi = times.length - 1;
  if (hi < 0) return 0;
  if (t >= (times[hi] as number)) return hi;
  while (lo < hi) {
    const mid = (lo + hi + 1) >> 1;
    if ((times[mid] as number) <= t) lo = mid;
    else hi = mid - 1;
  }
  return lo;
}

export class PlaybackClock {
  private anchorWall = 0;
  /** Drive time (s, in the drive's own timestamps) at `anchorWall`. */
  private anchorMedia: number;
  private _playing = false;
  private _speed = 1;
  /** Playback stops on this frame (the end of the selected range, or the last frame). */
  stopAt: number;

  constructor(private readonly times: ArrayLike<number>) {
    this.anchorMedia = times.length ? (times[0] as number) : 0;
    this.stopAt = Math.max(0, times.length - 1);
  }

  get playing(): boolean {
    return this._playing;
  }

  get speed(): number {
    return this._speed;
  }

  get length(): number {
    return this.times.length;
  }

  mediaTime(now: number): number {
    if (!this._playing) return this.anchorMedia;
    // A requestAnimationFrame timestamp can be a little earlier than the performance.now()
    // that play() was called with: never run backwards from the anchor.
    return this.anchorMedia + (Math.max(0, now - this.anchorWall) / 1000) * this._speed;
  }

  /** The frame on screen at `now`; stops playback when it reaches `stopAt`. */
  frameAt(now: number): number {
    const f = frameAtTime(this.times, this.mediaTime(now));
    if (this._playing && f >= this.stopAt) {
      this.seek(this.stopAt);
      return this.stopAt;
    }
    return f;
  }

  play(now: number): void {
    if (this._playing || this.times.length === 0) return;
    if (frameAtTime(this.times, this.anchorMedia) >= this.stopAt) return;
    this.anchorWall = now;
    this._playing = true;
  }

  pause(now: number): void {
    if (!this._playing) return;
    this.anchorMedia = this.mediaTime(now);
    this._playing = false;
  }

  setSpeed(speed: number, now: number): void {
    this.anchorMedia = this.mediaTime(now);
    this.anchorWall = now;
    this._speed = Math.min(2, Math.max(0.25, speed));
  }

  /** Shows `frame` (paused). */
  seek(frame: number): void {
    const n = this.times.length;
    if (n === 0) return;
    const f = Math.min(n - 1, Math.max(0, Math.round(frame)));
    this.anchorMedia = this.times[f] as number;
    this._playing = false;
  }
}

/** The next speed up (+1) or down (-1) from SPEEDS. */
export function stepSpeed(speed: number, direction: 1 | -1): number {
  const i = SPEEDS.findIndex((s) => s >= speed - 1e-9);
  const at = i < 0 ? SPEEDS.length - 1 : i;
  const next = Math.min(SPEEDS.length - 1, Math.max(0, at + direction));
  return SPEEDS[next] as number;
}
