// The labeling player: one requestAnimationFrame loop that reads the clock,
// polls the input, feeds the per-frame sampler (sampler.ts) and draws the
// frame on the canvas. It lives outside component state: the page updates the DOM it
// needs every animation frame (wheel, cursor) through `onFrame`, without re-rendering, and
// renders the rest from `getSnapshot()` through `subscribe()` (snapshot.ts), which tells it
// only when the snapshot changed: at most every SNAPSHOT_MS while playing, at once otherwise.
//
// The picture never runs behind the clock: when the frame due is not decoded
// (chunks slow or failing), playback waits on the frame on screen ("buffering":
// the clock stops, the counter and cursor stay, nothing is recorded) and goes on
// by itself once the next frames are decoded. Play pressed on a frame not drawn
// yet waits for it the same way, so playback always starts on the frame it was
// started from. Only the frame drawn on the canvas is ever polled for a correction.

import { PlaybackClock, stepSpeed } from "./clock";
import type { FrameCache } from "./frames";
import { type InputState, pollInput } from "./input";
import { FrameSampler, type Sample } from "./sampler";
import { type EngineSnapshot, INITIAL_SNAPSHOT, sameSnapshot, takeSnapshot } from "./snapshot";

/** While playing, the page's snapshot is renewed at most this often (the frame counter moves every frame). */
export const SNAPSHOT_MS = 100;

export interface DriveTrack {
  nFrames: number;
  /** Frame timestamps (s). */
  times: ArrayLike<number>;
  /** θ per frame, in [-1, 1] of thetaMaxDeg. */
  theta: ArrayLike<number>;
  thetaMaxDeg: number;
  fps: number;
}

export interface Range {
  start: number;
  end: number;
}

export interface EngineView {
  frame: number;
  playing: boolean;
  speed: number;
  recording: boolean;
  input: InputState;
  range: Range | null;
  /** Playing, but waiting for the next frames to be decoded (clock stopped, not recording). */
  buffering: boolean;
}

export interface PlaybackStats {
  /** Frames whose time came while their image was not decoded yet (during playback). */
  lateFrames: number;
  /** Frames drawn during playback. */
  shownFrames: number;
  /** Times playback waited for frames, and for how long in all (ms). */
  stalls: number;
  stalledMs: number;
  /** Milliseconds from the last seek to its frame being on the canvas. */
  lastSeekMs: number | null;
  maxSeekMs: number;
  /** Samples recorded on this page, and how many of them went to frames never drawn (interpolated). */
  samples: SampleCounts;
  /** The same for the last take (one press of play while recording). */
  lastTake: SampleCounts;
}

export interface SampleCounts {
  recorded: number;
  interpolated: number;
}

/** Above this share of interpolated samples in a take the page warns that the display drops frames. */
export const DROPPED_FRAMES_WARN = 0.1;

/**
 * The share of interpolated (never drawn) frames in `counts`, and whether it is worth a
 * warning: above DROPPED_FRAMES_WARN over at least `minSamples` samples (a take's first
 * frames alone say little).
 */
export function droppedFrames(counts: SampleCounts, minSamples = 20): { share: number; warn: boolean } {
  const share = counts.recorded > 0 ? counts.interpolated / counts.recorded : 0;
  return { share, warn: counts.recorded >= minSamples && share > DROPPED_FRAMES_WARN };
}

export interface EngineOptions {
  drive: DriveTrack;
  frames: FrameCache | null;
  canvas: HTMLCanvasElement;
  /**
   * Samples as the sampler finalizes them (to the buffer), with the take that recorded
   * them: 1 for the first press of play, 2 for the next, ... A take's first samples can
   * come in the same animation frame as the first view that shows it playing, so a take
   * is told by this number, never by watching the view.
   */
  onSamples: (samples: Sample[], take: number) => void;
  onFrame?: (view: EngineView) => void;
  /** Drawn when the drive has no images (telemetry-only drives). */
  drawPlaceholder?: (ctx: CanvasRenderingContext2D, frame: number) => void;
}

export class LabelingEngine {
  readonly clock: PlaybackClock;
  readonly stats: PlaybackStats = {
    lateFrames: 0,
    shownFrames: 0,
    stalls: 0,
    stalledMs: 0,
    lastSeekMs: null,
    maxSeekMs: 0,
    samples: { recorded: 0, interpolated: 0 },
    lastTake: { recorded: 0, interpolated: 0 },
  };
  /**
   * Per frame, how its newest sample on this page was taken: 0 none, 1 drawn (the mean of its
   * polls), 2 interpolated (the frame was never drawn: skipped by fast playback or a display
   * that drops animation frames).
   */
  readonly frameSource: Uint8Array;
  /** Record corrections while playing. */
  recording = true;
  /** The frames to label; null = the whole drive. */
  range: Range | null = null;

  private readonly sampler: FrameSampler;
  private readonly ctx: CanvasRenderingContext2D | null;
  private raf = 0;
  /** The frame on the canvas (-1: none yet), and whether it must be drawn again. */
  private onScreen = -1;
  private dirty = true;
  /** Waiting for frames while playing (see the top of this file); since when. */
  private stalledSince: number | null = null;
  private seekStart: number | null = null;
  private seekFrame = -1;
  private view: EngineView;
  private lastTick = 0;
  private resumeFrame = -1;
  private take = 0;
  private snapshot: EngineSnapshot = INITIAL_SNAPSHOT;
  private lastPublished = Number.NEGATIVE_INFINITY;
  private readonly listeners = new Set<() => void>();

  constructor(private readonly o: EngineOptions) {
    this.clock = new PlaybackClock(o.drive.times);
    this.frameSource = new Uint8Array(o.drive.nFrames);
    this.sampler = new FrameSampler((samples) => {
      this.count(samples);
      o.onSamples(samples, this.take);
    });
    this.ctx = o.canvas.getContext("2d");
    this.view = {
      frame: 0,
      playing: false,
      speed: 1,
      recording: true,
      input: pollInput(0),
      range: null,
      buffering: false,
    };
    if (o.frames) o.frames.onReady = () => (this.dirty = true);
  }

  start(): void {
    const loop = (now: number) => {
      this.tick(now);
      this.raf = requestAnimationFrame(loop);
    };
    this.raf = requestAnimationFrame(loop);
  }

  /** Calls `listener` whenever getSnapshot() changed; returns the unsubscribe (for useSyncExternalStore). */
  readonly subscribe = (listener: () => void): (() => void) => {
    this.listeners.add(listener);
    return () => this.listeners.delete(listener);
  };

  /** The view and the stats as one immutable object (the same object until one of them changes). */
  readonly getSnapshot = (): EngineSnapshot => this.snapshot;

  destroy(): void {
    this.listeners.clear();
    cancelAnimationFrame(this.raf);
    this.sampler.end();
    this.o.frames?.dispose();
  }

  get frame(): number {
    return this.view.frame;
  }

  /**
   * The clock's "now" for play, pause and speed changes: the last animation frame's time,
   * so pausing freezes the frame that was on screen and polled (rule 4 of sampler.ts), not
   * one the clock reached between two animation frames that no poll saw.
   */
  private clockNow(): number {
    return this.lastTick || performance.now();
  }

  /** Playing, or waiting for frames to go on playing. */
  get playing(): boolean {
    return this.clock.playing || this.stalledSince !== null;
  }

  get buffering(): boolean {
    return this.stalledSince !== null;
  }

  togglePlay(): void {
    if (this.playing) this.pause();
    else this.play();
  }

  play(): void {
    if (this.playing) return;
    const now = this.clockNow();
    const r = this.activeRange();
    // At (or past) the end of the range, play it again from its start.
    if (this.view.frame >= r.end || this.view.frame < r.start) this.seek(r.start);
    this.take++; // after the seek, whose end() closes nothing of this take
    if (this.recording) this.stats.lastTake = { recorded: 0, interpolated: 0 };
    if (this.o.frames && this.onScreen !== this.view.frame) {
      // The frame to start from is not on the canvas yet (the page just opened, or a seek):
      // wait for it as in a stall, so playback starts on it. Starting the clock now would
      // let a late first animation frame skip it, and the frames after it, unseen.
      this.clock.seek(this.view.frame);
      this.stalledSince = now;
      this.resumeFrame = -1;
      return;
    }
    this.clock.stopAt = r.end;
    this.clock.play(now);
    // The segment starts with the frame on screen when play is pressed, even if the
    // clock is past it by the first animation frame (rule 4 of sampler.ts).
    this.resumeFrame = this.clock.playing && this.onScreen === this.view.frame ? this.view.frame : -1;
  }

  pause(): void {
    this.endStall(this.clockNow());
    this.resumeFrame = -1;
    this.clock.pause(this.clockNow());
    this.sampler.end();
  }

  step(delta: number): void {
    this.seek(this.view.frame + delta);
  }

  seek(frame: number): void {
    this.endStall(this.clockNow());
    this.sampler.end();
    this.clock.seek(frame);
    this.seekStart = performance.now();
    this.seekFrame = this.clock.frameAt(this.seekStart);
    this.view.frame = this.seekFrame;
    void this.o.frames?.ensure(this.seekFrame);
  }

  setSpeed(speed: number): void {
    this.clock.setSpeed(speed, this.clockNow());
  }

  speedStep(direction: 1 | -1): void {
    this.setSpeed(stepSpeed(this.clock.speed, direction));
  }

  setRange(range: Range | null): void {
    this.range = range && range.end >= range.start ? range : null;
    if (this.playing) this.clock.stopAt = this.activeRange().end;
  }

  setRecording(on: boolean): void {
    if (!on) this.sampler.end();
    this.recording = on;
  }

  private count(samples: Sample[]): void {
    const { stats } = this;
    for (const x of samples) {
      const interpolated = x.drawn === false;
      if (x.frame >= 0 && x.frame < this.frameSource.length) this.frameSource[x.frame] = interpolated ? 2 : 1;
      stats.samples.recorded++;
      stats.lastTake.recorded++;
      if (interpolated) {
        stats.samples.interpolated++;
        stats.lastTake.interpolated++;
      }
    }
  }

  private activeRange(): Range {
    return this.range ?? { start: 0, end: this.o.drive.nFrames - 1 };
  }

  /** One animation frame (exported for tests that drive it by hand). */
  tick(now: number): void {
    this.lastTick = now;
    const input = pollInput(now);
    if (this.stalledSince !== null && this.framesReady(this.view.frame)) {
      // The next frames are decoded: go on from the frame on screen.
      this.endStall(now);
      this.clock.stopAt = this.activeRange().end;
      this.clock.play(now);
    }
    const wasPlaying = this.clock.playing;
    let frame = this.clock.frameAt(now);
    const r = this.activeRange();
    if (wasPlaying && this.o.frames && !this.o.frames.get(frame)) frame = this.stall(frame, now);
    const playing = this.clock.playing;
    const moving = wasPlaying && this.stalledSince === null;
    this.draw(frame, moving);
    // A poll belongs to the frame on the canvas, never to one the clock reached but could not draw.
    const shown = this.onScreen === frame;
    if (moving && this.recording && shown) {
      const t = Date.now();
      const first = this.resumeFrame;
      if (first >= r.start && first < frame) this.sampler.poll(first, input.value, t);
      if (frame >= r.start && frame <= r.end) this.sampler.poll(frame, input.value, t);
    }
    if (wasPlaying) this.resumeFrame = -1;
    if (wasPlaying && !playing && this.stalledSince === null) this.sampler.end(); // reached the end of the range
    this.view = {
      frame,
      playing: this.playing,
      speed: this.clock.speed,
      recording: this.recording,
      input,
      range: this.range,
      buffering: this.stalledSince !== null,
    };
    if (this.o.frames) {
      const ahead = Math.ceil(this.o.drive.fps * Math.max(1, this.clock.speed) * 4);
      this.o.frames.prefetch(frame, ahead);
    }
    this.o.onFrame?.(this.view);
    this.publish(now);
  }

  private publish(now: number): void {
    if (this.view.playing && now - this.lastPublished < SNAPSHOT_MS) return;
    const next = takeSnapshot(this.view, this.stats, this.o.frames?.health ?? null);
    if (sameSnapshot(this.snapshot, next)) return;
    this.snapshot = next;
    this.lastPublished = now;
    for (const listener of this.listeners) listener();
  }

  /**
   * The frame due (`due`) is not decoded: stop the clock on the frame on screen if this
   * playback reached it, else on the first frame due (the range moved past the one on screen).
   * The held frame gets its sample; nothing is recorded until frames come. Returns the
   * frame the clock now shows.
   */
  private stall(due: number, now: number): number {
    const r = this.activeRange();
    const reached = this.onScreen >= r.start && this.onScreen >= this.view.frame && this.onScreen < due;
    const held = reached ? this.onScreen : Math.min(due, Math.max(r.start, this.view.frame));
    this.stats.lateFrames++;
    this.stats.stalls++;
    this.stalledSince = now;
    this.sampler.hold();
    this.clock.seek(held); // stops the clock there (paused), the page still shows "playing"
    this.resumeFrame = -1; // the segment goes on with the next frame drawn

    return held;
  }

  private endStall(now: number): void {
    if (this.stalledSince === null) return;
    this.stats.stalledMs += Math.max(0, now - this.stalledSince);
    this.stalledSince = null;
  }

  /** Whether `frame` and the half second after it (at the current speed) are decoded. */
  private framesReady(frame: number): boolean {
    const frames = this.o.frames;
    if (!frames) return true;
    const end = Math.min(
      this.activeRange().end,
      frame + Math.ceil(this.o.drive.fps * this.clock.speed * 0.5),
    );
    for (let f = frame; f <= end; f++) if (!frames.get(f)) return false;
    return true;
  }

  private draw(frame: number, playing: boolean): void {
    if ((frame === this.onScreen && !this.dirty) || !this.ctx) return;
    const { canvas } = this.o;
    const frames = this.o.frames;
    if (!frames) {
      this.o.drawPlaceholder?.(this.ctx, frame);
    } else {
      const bitmap = frames.get(frame);
      if (!bitmap) return; // the previous frame stays on screen until this one is decoded
      if (canvas.width !== bitmap.width || canvas.height !== bitmap.height) {
        canvas.width = bitmap.width;
        canvas.height = bitmap.height;
      }
      this.ctx.drawImage(bitmap, 0, 0);
    }
    const fresh = frame !== this.onScreen;
    this.onScreen = frame;
    this.dirty = false;
    if (playing && fresh) this.stats.shownFrames++;
    if (this.seekStart !== null && frame === this.seekFrame) {
      const ms = performance.now() - this.seekStart;
      this.stats.lastSeekMs = ms;
      this.stats.maxSeekMs = Math.max(this.stats.maxSeekMs, ms);
      this.seekStart = null;
    }
  }
}
