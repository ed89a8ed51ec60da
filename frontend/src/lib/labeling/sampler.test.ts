import { describe, expect, it } from "vitest";
import { frameAtTime, PlaybackClock } from "./clock";
import { FrameSampler, interpolateGap, type Sample } from "./sampler";

function collect() {
  const out: Sample[] = [];
  const sampler = new FrameSampler((s) => out.push(...s));
  return { out, sampler };
}

describe("FrameSampler", () => {
  it("holds through a wait for frames: the held frame is sampled once, the segment goes on", () => {
    const { out, sampler } = collect();
    sampler.poll(4, 0.2, 0);
    sampler.poll(5, 0.4, 50);
    sampler.hold(); // frame 6 is not decoded: playback waits on 5
    expect(out.map((s) => s.frame)).toEqual([4, 5]);
    sampler.poll(5, 0.9, 5000); // playback goes on from 5: no second sample of it
    sampler.poll(7, 0.8, 5100); // 6 skipped: interpolated between 5 and 7
    sampler.end();
    expect(out.map((s) => s.frame)).toEqual([4, 5, 6, 7]);
    expect(out[1]?.c).toBeCloseTo(0.4);
    expect(out[1]?.t).toBe(50); // the held frame keeps the time it came on screen
    expect(out[2]?.c).toBeCloseTo(0.6);
    expect(out[2]?.t).toBe(5050); // interpolated from the end of the wait, not across it
  });

  it("gives a frame the mean of the polls while it was on screen", () => {
    const { out, sampler } = collect();
    sampler.poll(5, 0.1, 1000);
    sampler.poll(5, 0.3, 1016);
    sampler.poll(6, 0.5, 1033);
    sampler.end();
    expect(out).toEqual([
      { frame: 5, c: expect.closeTo(0.2), t: 1000, drawn: true },
      { frame: 6, c: 0.5, t: 1033, drawn: true },
    ]);
  });

  it("interpolates frames that fast playback skipped, linear in frame index", () => {
    const { out, sampler } = collect();
    sampler.poll(10, 0, 0);
    sampler.poll(13, 0.6, 300);
    sampler.end();
    expect(out.map((s) => s.frame)).toEqual([10, 11, 12, 13]);
    expect(out[1]?.c).toBeCloseTo(0.2);
    expect(out[2]?.c).toBeCloseTo(0.4);
    expect(out[1]?.t).toBe(100);
    expect(out.map((s) => s.drawn)).toEqual([true, false, false, true]); // which frames were on screen
  });

  it("never interpolates across segments (pause, seek)", () => {
    const { out, sampler } = collect();
    sampler.poll(1, 0.5, 0);
    sampler.end();
    sampler.poll(8, -0.5, 500);
    sampler.end();
    expect(out.map((s) => s.frame)).toEqual([1, 8]);
  });

  it("starts a new segment when the frame goes backwards", () => {
    const { out, sampler } = collect();
    sampler.poll(9, 0.5, 0);
    sampler.poll(3, 0.1, 10);
    sampler.poll(5, 0.3, 20);
    sampler.end();
    expect(out.map((s) => s.frame)).toEqual([9, 3, 4, 5]);
  });

  it("ignores bad input", () => {
    const { out, sampler } = collect();
    sampler.poll(-1, 0.5, 0);
    sampler.poll(1.5, 0.5, 0);
    sampler.poll(2, Number.NaN, 0);
    sampler.end();
    expect(out).toEqual([]);
  });

  it("gives every frame of a played range exactly one sample at any speed", () => {
    // A 30 fps drive of 90 frames on a 60 Hz display, at each speed.
    const times = Array.from({ length: 90 }, (_, i) => i / 30);
    for (const speed of [0.25, 0.5, 1, 1.5, 2]) {
      const clock = new PlaybackClock(times);
      clock.stopAt = 80;
      clock.seek(10);
      clock.setSpeed(speed, 0);
      clock.play(0);
      const { out, sampler } = collect();
      for (let now = 0; clock.playing || now === 0; now += 1000 / 60) {
        const frame = clock.frameAt(now);
        sampler.poll(frame, Math.sin(frame / 10), now);
      }
      sampler.end();
      const frames = out.map((s) => s.frame);
      expect(frames).toEqual(Array.from({ length: 71 }, (_, i) => 10 + i));
      // A constant-per-frame input comes back exactly (within interpolation of a smooth signal).
      for (const s of out) expect(s.c).toBeCloseTo(Math.sin(s.frame / 10), 1);
    }
  });
});

describe("interpolateGap", () => {
  it("is empty for neighbouring frames", () => {
    expect(interpolateGap({ frame: 1, c: 0, t: 0 }, { frame: 2, c: 1, t: 1 })).toEqual([]);
  });
});

describe("PlaybackClock", () => {
  const times = [0, 0.05, 0.1, 0.15, 0.2, 0.25];

  it("finds the frame on screen by binary search", () => {
    expect(frameAtTime(times, -1)).toBe(0);
    expect(frameAtTime(times, 0.07)).toBe(1);
    expect(frameAtTime(times, 0.1)).toBe(2);
    expect(frameAtTime(times, 9)).toBe(5);
  });

  it("advances with wall time times speed and stops on stopAt", () => {
    const clock = new PlaybackClock(times);
    clock.setSpeed(2, 0);
    clock.play(0);
    expect(clock.frameAt(50)).toBe(2);
    clock.stopAt = 3;
    expect(clock.frameAt(1000)).toBe(3);
    expect(clock.playing).toBe(false);
    expect(clock.frameAt(2000)).toBe(3);
  });

  it("keeps its position through pause and speed changes", () => {
    const clock = new PlaybackClock(times);
    clock.play(0);
    clock.pause(110);
    expect(clock.frameAt(5000)).toBe(2);
    clock.play(5000);
    clock.setSpeed(0.5, 5000);
    expect(clock.frameAt(5100)).toBe(3); // 0.11 + 0.05
  });

  it("never runs backwards from where play() anchored it", () => {
    const clock = new PlaybackClock(times);
    clock.seek(3);
    clock.play(1000);
    expect(clock.frameAt(990)).toBe(3); // a rAF timestamp from just before the keypress
  });

  it("seeks to a frame, clamped, and pauses", () => {
    const clock = new PlaybackClock(times);
    clock.play(0);
    clock.seek(4);
    expect(clock.playing).toBe(false);
    expect(clock.frameAt(100)).toBe(4);
    clock.seek(99);
    expect(clock.frameAt(0)).toBe(5);
  });
});
