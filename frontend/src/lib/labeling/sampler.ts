// The per-frame sampling rule: how input polls become correction samples.
//
// THE RULE. Every frame of the labeled range gets exactly one sample, keyed by
// its frame index, whatever the playback speed:
//
// 1. Input is polled once per animation frame (requestAnimationFrame). Each
//    poll is attributed to the drive frame that the playback clock puts on
//    screen at that instant.
// 2. A frame that was on screen for at least one poll gets the MEAN of those
//    polls (at 0.25× a 20 fps frame stays ~12 polls; at 1× ~3).
// 3. A frame that fast playback skipped (no poll saw it, e.g. a 30 fps drive
//    at 2× on a 60 Hz display) gets the LINEAR INTERPOLATION, by frame index,
//    between the two nearest polled frames on either side in the same
//    recording segment.
// 4. A segment is one uninterrupted stretch of playback while recording. It
//    starts with the frame on screen when play is pressed (that frame gets at
//    least the first poll) and ends at pause, seek, the end of the selected
//    range or the end of the drive. Pausing freezes the clock at the last
//    animation frame, so the frame left on screen is the last one polled, and
//    the end of a range is clamped so it is always shown: rule 3 never has to
//    extrapolate. Samples are never interpolated across segments.
//    Playback that waits for a frame to be decoded (buffering) does not end
//    the segment: the frame left on screen gets its sample when the wait
//    starts (`hold`), nothing is polled while it lasts, and the segment goes
//    on with the next frame shown. No sample is ever taken for a frame that
//    was not on screen (the engine polls only the frame it has drawn).
// 5. Labeling a frame again (a new segment over it, or a relabeled range)
//    produces a new sample for the same frame index that supersedes the old
//    one; the buffer keeps only the newest per frame until it is sent.
//
// The client time of a sample is the wall-clock time (ms since the epoch) at
// which its frame first came on screen; interpolated frames interpolate it.
// Each sample says whether its frame was drawn (`drawn: false`: interpolated, rule 3),
// so the page can show how many frames a slow display skipped.

export interface Sample {
  frame: number;
  /** Correction in [-1, 1] of the device range (see mapping.ts). */
  c: number;
  /** Wall-clock ms since the epoch. */
  t: number;
  /** Whether the frame was on screen (its polls' mean); false: interpolated (rule 3). Unset: not known. */
  drawn?: boolean;
  /** The page's id of the take that recorded it (its start time in ms), sent with its batch. */
  take?: number;
}

export class FrameSampler {
  private cur = -1;
  private sum = 0;
  private n = 0;
  private firstT = 0;
  /** The last finalized polled frame of this segment, for interpolation. */
  private prev: Sample | null = null;

  constructor(private readonly emit: (samples: Sample[]) => void) {}

  /** One input poll while `frame` is on screen and recording is on. */
  poll(frame: number, value: number, now: number): void {
    if (!Number.isInteger(frame) || frame < 0 || !Number.isFinite(value)) return;
    // After a hold, the held frame has its sample: further polls of it add nothing, but they
    // move the interpolation anchor's time to now, so frames skipped right after the wait get
    // times after it (not times inside the wait, when they were not on screen).
    if (this.cur < 0 && this.prev && frame === this.prev.frame) {
      this.prev = { ...this.prev, t: now };
      return;
    }
    if (this.cur < 0 && this.prev && frame < this.prev.frame) this.end();
    if (this.cur >= 0 && frame < this.cur) this.end(); // went backwards: a new segment
    if (frame !== this.cur) {
      this.finalize();
      this.cur = frame;
      this.sum = 0;
      this.n = 0;
      this.firstT = now;
    }
    this.sum += value;
    this.n += 1;
  }

  /** Ends the segment (pause, seek, end of range): the frame on screen gets its sample now. */
  end(): void {
    this.finalize();
    this.prev = null;
  }

  /**
   * Playback waits (buffering) with the current frame on screen: it gets its sample now,
   * the segment stays open (the next frame shown continues it, interpolated from this one).
   */
  hold(): void {
    this.finalize();
  }

  /** The frame currently collecting polls, or -1. */
  get current(): number {
    return this.cur;
  }

  private finalize(): void {
    if (this.cur < 0 || this.n === 0) {
      this.cur = -1;
      return;
    }
    const sample: Sample = { frame: this.cur, c: this.sum / this.n, t: this.firstT, drawn: true };
    const out = this.prev ? interpolateGap(this.prev, sample) : [];
    out.push(sample);
    this.prev = sample;
    this.cur = -1;
    this.n = 0;
    this.emit(out);
  }
}

/** Samples for the frames strictly between `a` and `b`, linear in frame index. */
export function interpolateGap(a: Sample, b: Sample): Sample[] {
  const out: Sample[] = [];
  const span = b.frame - a.frame;
  for (let f = a.frame + 1; f < b.frame; f++) {
    const w = (f - a.frame) / span;
    out.push({ frame: f, c: a.c + (b.c - a.c) * w, t: Math.round(a.t + (b.t - a.t) * w), drawn: false });
  }
  return out;
}
