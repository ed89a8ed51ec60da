// The labeling player: one requestAnimationFrame loop that reads the clock,
// polls the input, feeds the per-frame sampler (sampler.ts) and draws the
// frame on the canvas. It lives outside component state; the page subscribes
// to `onFrame` and updates the DOM it needs (wheel, cursor) without re-rendering.

import { PlaybackClock, stepSpeed } from "./clock";
import type { FrameCache } from "./frames";
import { type InputState, pollInput } from "./input";
import { FrameSampler, type Sample } from "./sampler";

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
}

export interface PlaybackStats {
  /** Frames whose time came while their image was not decoded yet (during playback). */
  lateFrames: number;
  /** Frames drawn during playback. */
  shownFrames: number;
  /** Milliseconds from the last seek to its frame being on the canvas. */
  lastSeekMs: number | null;
  maxSeekMs: number;
}

export interface EngineOptions {
  drive: DriveTrack;
  frames: FrameCache | null;
  canvas: HTMLCanvasElement;
  /** Samples as the sampler finalizes them (to the buffer). */
  onSamples: (samples: Sample[]) => void;
  onFrame?: (view: EngineView) => void;
  /** Drawn when the drive has no images (telemetry-only drives). */
  drawPlaceholder?: (ctx: CanvasRenderingContext2D, frame: number) => void;
}

export class LabelingEngine {
  readonly clock: PlaybackClock;
  readonly stats: PlaybackStats = { lateFrames: 0, shownFrames: 0, lastSeekMs: null, maxSeekMs: 0 };
  /** Record corrections while playing. */
  recording = true;
  /** The frames to label; null = the whole drive. */
  range: Range | null = null;

  private readonly sampler: FrameSampler;
  private readonly ctx: CanvasRenderingContext2D | null;
  private raf = 0;
  private drawn = -1;
  private lastLate = -1;
  private seekStart: number | null = null;
  private seekFrame = -1;
  private view: EngineView;
  private lastTick = 0;
  private resumeFrame = -1;

  constructor(private readonly o: EngineOptions) {
    this.clock = new PlaybackClock(o.drive.times);
    this.sampler = new FrameSampler(o.onSamples);
    this.ctx = o.canvas.getContext("2d");
    this.view = { frame: 0, playing: false, speed: 1, recording: true, input: pollInput(0), range: null };
    if (o.frames) o.frames.onReady = () => (this.drawn = -1);
  }

  start(): void {
    const loop = (now: number) => {
      this.tick(now);
      this.raf = requestAnimationFrame(loop);
    };
    this.raf = requestAnimationFrame(loop);
  }

  destroy(): void {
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

  togglePlay(): void {
    if (this.clock.playing) this.pause();
    else this.play();
  }

  play(): void {
    const now = this.clockNow();
    const r = this.activeRange();
    // At (or past) the end of the range, play it again from its start.
    if (this.view.frame >= r.end || this.view.frame < r.start) this.seek(r.start);
    this.clock.stopAt = r.end;
    this.clock.play(now);
    // The segment starts with the frame on screen when play is pressed, even if the
    // clock is past it by the first animation frame (rule 4 of sampler.ts).
    this.resumeFrame = this.clock.playing ? this.view.frame : -1;
  }

  pause(): void {
    this.resumeFrame = -1;
    this.clock.pause(this.clockNow());
    this.sampler.end();
  }

  step(delta: number): void {
    this.seek(this.view.frame + delta);
  }

  seek(frame: number): void {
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
    if (this.clock.playing) this.clock.stopAt = this.activeRange().end;
  }

  setRecording(on: boolean): void {
    if (!on) this.sampler.end();
    this.recording = on;
  }

  private activeRange(): Range {
    return this.range ?? { start: 0, end: this.o.drive.nFrames - 1 };
  }

  /** One animation frame (exported for tests that drive it by hand). */
  tick(now: number): void {
    this.lastTick = now;
    const input = pollInput(now);
    const wasPlaying = this.clock.playing;
    const frame = this.clock.frameAt(now);
    const playing = this.clock.playing;
    const r = this.activeRange();
    if (wasPlaying && this.recording) {
      const t = Date.now();
      const first = this.resumeFrame;
      if (first >= r.start && first < frame) this.sampler.poll(first, input.value, t);
      if (frame >= r.start && frame <= r.end) this.sampler.poll(frame, input.value, t);
    }
    if (wasPlaying) this.resumeFrame = -1;
    if (wasPlaying && !playing) this.sampler.end(); // reached the end of the range
    this.draw(frame, wasPlaying);
    this.view = {
      frame,
      playing,
      speed: this.clock.speed,
      recording: this.recording,
      input,
      range: this.range,
    };
    if (this.o.frames) {
      const ahead = Math.ceil(this.o.drive.fps * Math.max(1, this.clock.speed) * 4);
      this.o.frames.prefetch(frame, ahead);
    }
    this.o.onFrame?.(this.view);
  }

  private draw(frame: number, playing: boolean): void {
    if (frame === this.drawn || !this.ctx) return;
    const { canvas } = this.o;
    const frames = this.o.frames;
    if (!frames) {
      this.o.drawPlaceholder?.(this.ctx, frame);
    } else {
      const bitmap = frames.get(frame);
      if (!bitmap) {
        if (playing && frame !== this.lastLate) {
          this.stats.lateFrames++;
          this.lastLate = frame;
        }
        return; // the previous frame stays on screen until this one is decoded
      }
      if (canvas.width !== bitmap.width || canvas.height !== bitmap.height) {
        canvas.width = bitmap.width;
        canvas.height = bitmap.height;
      }
      this.ctx.drawImage(bitmap, 0, 0);
    }
    this.drawn = frame;
    if (playing) this.stats.shownFrames++;
    if (this.seekStart !== null && frame === this.seekFrame) {
      const ms = performance.now() - this.seekStart;
      this.stats.lastSeekMs = ms;
      this.stats.maxSeekMs = Math.max(this.stats.maxSeekMs, ms);
      this.seekStart = null;
    }
  }
}
