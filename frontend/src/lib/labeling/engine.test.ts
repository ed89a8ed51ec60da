import { describe, expect, it } from "vitest";
import { droppedFrames, LabelingEngine, SNAPSHOT_MS } from "./engine";
import { FrameCache } from "./frames";
import type { Sample } from "./sampler";

const FPS = 20;
const N = 100;

/** A drive of N frames whose chunks 2.. fail while `failing` is set; the canvas records what it drew. */
function setup() {
  const state = { failing: false, requests: 0 };
  const drawn: number[] = [];
  const samples: Sample[] = [];
  /** The take of each sample, and how many views had shown playback when it came. */
  const takes: { take: number; playingViews: number }[] = [];
  let playingViews = 0;
  const frames = new FrameCache({
    nFrames: N,
    chunkSize: 10,
    concurrency: 1,
    backoff: { baseMs: 5, maxMs: 20, jitter: 0 },
    load: async (chunk) => {
      state.requests++;
      if (state.failing && chunk >= 2) throw new Error("HTTP 503");
      return Array.from({ length: 10 }, (_, i) => new Blob([String(chunk * 10 + i)]));
    },
    decode: async (blob) =>
      ({ width: 1, height: 1, close() {}, frame: Number(await blob.text()) }) as unknown as ImageBitmap,
  });
  const ctx = { drawImage: (b: { frame: number }) => drawn.push(b.frame) };
  const canvas = { width: 1, height: 1, getContext: () => ctx } as unknown as HTMLCanvasElement;
  const times = Float64Array.from({ length: N }, (_, i) => i / FPS);
  const engine = new LabelingEngine({
    drive: { nFrames: N, times, theta: new Float32Array(N), thetaMaxDeg: 30, fps: FPS },
    frames,
    canvas,
    onSamples: (s, take) => {
      samples.push(...s);
      takes.push(...s.map(() => ({ take, playingViews })));
    },
    onFrame: (v) => {
      if (v.playing) playingViews++;
    },
  });
  return { state, drawn, samples, takes, frames, engine };
}

const settle = (ms = 5) => new Promise((r) => setTimeout(r, ms));

/** `ticks` animation frames at 60 Hz after `now`, letting decodes finish; then pauses. */
async function playFor(engine: LabelingEngine, now: number, ticks: number): Promise<void> {
  for (let i = 0; i < ticks; i++) {
    now += 1000 / 60;
    engine.tick(now);
    await settle(1);
  }
  engine.pause();
  engine.tick(now);
}

describe("LabelingEngine while frames are missing", () => {
  it("waits on the frame on screen, records nothing meanwhile, and goes on by itself", async () => {
    const { state, drawn, samples, frames, engine } = setup();
    state.failing = true;
    let now = 1000;
    engine.tick(now);
    await settle(20);
    engine.tick(now);
    engine.play();
    // 60 animation frames a second for 3 s of wall time: the clock would reach frame 60.
    for (let i = 0; i < 180; i++) {
      now += 1000 / 60;
      engine.tick(now);
      if (i % 10 === 0) await settle(1);
    }
    expect(engine.buffering).toBe(true);
    expect(engine.playing).toBe(true);
    expect(engine.frame).toBe(19); // the last decoded frame, still on screen
    expect(Math.max(...drawn)).toBe(19);
    expect(frames.health.failures).toBeGreaterThan(0);
    expect(frames.health.reason).toBe("HTTP 503");
    // Backoff, not a try per animation frame: 180 ticks, a handful of requests.
    expect(state.requests).toBeLessThan(20);

    state.failing = false;
    for (let i = 0; i < 240 && engine.frame < 60; i++) {
      now += 1000 / 60;
      engine.tick(now);
      await settle(1);
    }
    expect(engine.buffering).toBe(false);
    expect(engine.frame).toBeGreaterThanOrEqual(60);
    engine.pause();
    engine.tick(now);

    // Every sample belongs to a frame that was drawn, each frame once, none missing.
    const shown = new Set(drawn);
    expect(samples.filter((s) => !shown.has(s.frame))).toEqual([]);
    const got = samples.map((s) => s.frame);
    expect(got).toEqual(Array.from({ length: got.length }, (_, i) => i));
    expect(got.length).toBeGreaterThanOrEqual(60);
    expect(engine.stats.stalls).toBe(1);
  });

  it("does not poll a frame it sought to before it is decoded", async () => {
    const { drawn, samples, engine } = setup();
    const now = 1000;
    engine.seek(50);
    engine.play();
    engine.tick(now); // chunk 5 not decoded yet
    expect(engine.buffering).toBe(true);
    await playFor(engine, now, 60);
    expect(drawn[0]).toBe(50);
    expect(samples[0]?.frame).toBe(50);
    const shown = new Set(drawn);
    expect(samples.every((s) => shown.has(s.frame))).toBe(true);
  });

  it("starts on the frame it was played from, also when that frame was decoded but not drawn yet", async () => {
    const { drawn, samples, engine } = setup();
    let now = 1000;
    engine.tick(now);
    await settle(20); // chunk 0 decoded; no animation frame has drawn frame 0 yet
    engine.play();
    // The first animation frame after play comes late (a loaded machine): the clock alone
    // would be 4 frames on, past frames nobody saw.
    now += 200;
    engine.tick(now);
    await playFor(engine, now, 60);
    expect(drawn[0]).toBe(0);
    const got = samples.map((s) => s.frame);
    expect(got).toEqual(Array.from({ length: got.length }, (_, i) => i));
    expect(got.length).toBeGreaterThanOrEqual(20); // 1 s at 1x from frame 0
    const shown = new Set(drawn);
    expect(samples.every((s) => shown.has(s.frame))).toBe(true);
  });

  it("numbers each take, also for samples that come before any view shows it playing", async () => {
    const { samples, takes, engine } = setup();
    let now = 1000;
    engine.tick(now);
    await settle(20);
    engine.tick(now);
    engine.play();
    await playFor(engine, now, 30);
    now += 1000;
    const firstTake = samples.length;
    expect(firstTake).toBeGreaterThan(5);
    expect(takes.every((t) => t.take === 1)).toBe(true);

    // Again from frame 0, and the first animation frame after play comes late: frame 0's
    // sample is final within it, before that frame's view says "playing".
    engine.seek(0);
    engine.tick(now);
    engine.play();
    const viewsBefore = takes[takes.length - 1]?.playingViews ?? 0;
    now += 200;
    engine.tick(now);
    await playFor(engine, now, 30);
    const second = takes.slice(firstTake);
    expect(samples[firstTake]?.frame).toBe(0);
    expect(second[0]).toEqual({ take: 2, playingViews: viewsBefore });
    expect(second.every((t) => t.take === 2)).toBe(true);
  });
});

// Issue #23 item 9: with animation frames at 12-13 Hz, 45 % of frames got interpolated samples
// without ever being drawn, and nothing said so.
describe("LabelingEngine on a display that drops frames", () => {
  async function playAt(speed: number, frameMs: number) {
    const { drawn, samples, engine } = setup();
    let now = 1000;
    engine.tick(now);
    await settle(20);
    engine.tick(now);
    engine.setSpeed(speed);
    engine.play();
    for (let i = 0; i < 40; i++) {
      now += frameMs;
      engine.tick(now);
      await settle(1);
    }
    engine.pause();
    engine.tick(now);
    return { drawn: new Set(drawn), samples, engine };
  }

  it("marks the frames never drawn, counts their share and warns above 10 %", async () => {
    const { drawn, samples, engine } = await playAt(1, 80); // 12.5 Hz, 20 fps at 1x
    const skipped = samples.filter((s) => !drawn.has(s.frame)).map((s) => s.frame);
    expect(skipped.length).toBeGreaterThan(0);
    expect(samples.filter((s) => s.drawn === false).map((s) => s.frame)).toEqual(skipped);
    expect(samples.filter((s) => s.drawn === true).every((s) => drawn.has(s.frame))).toBe(true);
    expect([...engine.frameSource.slice(0, samples.length)].map((v) => v === 2)).toEqual(
      samples.map((s) => !drawn.has(s.frame)),
    );
    expect(engine.stats.samples).toEqual({ recorded: samples.length, interpolated: skipped.length });
    const { share, warn } = droppedFrames(engine.stats.lastTake);
    expect(share).toBeCloseTo(skipped.length / samples.length);
    expect(share).toBeGreaterThan(0.3);
    expect(warn).toBe(true);
  });

  it("draws every frame at 0.5x on the same display: nothing interpolated, no warning", async () => {
    const { drawn, samples, engine } = await playAt(0.5, 80);
    expect(samples.length).toBeGreaterThan(20);
    expect(samples.every((s) => s.drawn === true && drawn.has(s.frame))).toBe(true);
    expect(engine.stats.lastTake.interpolated).toBe(0);
    expect(droppedFrames(engine.stats.lastTake).warn).toBe(false);
  });
});

// The page renders from the snapshot: it must hear of every change (a pause, the samples of
// a take) and of nothing else, so an idle page does not re-render at all.
describe("LabelingEngine.subscribe", () => {
  it("tells the page of each change, at most every SNAPSHOT_MS while playing, and never while idle", async () => {
    const { engine } = setup();
    let calls = 0;
    const unsubscribe = engine.subscribe(() => calls++);
    let now = 1000;
    engine.tick(now);
    await settle(20);
    engine.tick(now);
    const idle = engine.getSnapshot();
    const before = calls;
    for (let i = 0; i < 60; i++) engine.tick((now += 1000 / 60)); // paused, nothing changes
    expect(calls).toBe(before);
    expect(engine.getSnapshot()).toBe(idle);

    engine.play();
    const playStart = calls;
    for (let i = 0; i < 60; i++) {
      engine.tick((now += 1000 / 60)); // one second at 60 Hz
      await settle(1);
    }
    const whilePlaying = calls - playStart;
    expect(whilePlaying).toBeGreaterThan(3);
    expect(whilePlaying).toBeLessThanOrEqual(1000 / SNAPSHOT_MS + 1);

    engine.pause();
    engine.tick(now);
    const paused = engine.getSnapshot();
    expect(paused.playing).toBe(false);
    expect(paused.samples.recorded).toBe(engine.stats.samples.recorded);
    expect(paused.samples.recorded).toBeGreaterThan(0);
    expect(paused.frame).toBe(engine.frame);

    unsubscribe();
    engine.seek(3);
    const after = calls;
    engine.tick(now);
    expect(calls).toBe(after);
    expect(engine.getSnapshot().frame).toBe(3);
  });
});
