// What the labeling page renders from the engine (engine.ts): one immutable object, replaced
// only when something in it changed, so a component reads it through
// useSyncExternalStore(engine.subscribe, engine.getSnapshot) and re-renders only then.

import type { EngineView, PlaybackStats, Range, SampleCounts } from "./engine";
import type { FrameHealth } from "./frames";
import type { InputSource } from "./input";

export interface EngineSnapshot {
  frame: number;
  playing: boolean;
  speed: number;
  recording: boolean;
  range: Range | null;
  source: InputSource;
  /** Playing, but waiting for the next frames to be decoded. */
  buffering: boolean;
  lateFrames: number;
  stalls: number;
  stalledMs: number;
  lastSeekMs: number | null;
  maxSeekMs: number;
  samples: SampleCounts;
  lastTake: SampleCounts;
  /** The frame cache's fetch failures (null: a telemetry-only drive, no frames to fetch). */
  frames: FrameHealth | null;
}

/** Before the engine exists (the page is loading the drive). */
export const INITIAL_SNAPSHOT: EngineSnapshot = {
  frame: 0,
  playing: false,
  speed: 1,
  recording: true,
  range: null,
  source: "none",
  buffering: false,
  lateFrames: 0,
  stalls: 0,
  stalledMs: 0,
  lastSeekMs: null,
  maxSeekMs: 0,
  samples: { recorded: 0, interpolated: 0 },
  lastTake: { recorded: 0, interpolated: 0 },
  frames: null,
};

export function takeSnapshot(
  view: EngineView,
  stats: PlaybackStats,
  frames: FrameHealth | null,
): EngineSnapshot {
  return {
    frame: view.frame,
    playing: view.playing,
    speed: view.speed,
    recording: view.recording,
    range: view.range,
    source: view.input.source,
    buffering: view.buffering,
    lateFrames: stats.lateFrames,
    stalls: stats.stalls,
    stalledMs: stats.stalledMs,
    lastSeekMs: stats.lastSeekMs,
    maxSeekMs: stats.maxSeekMs,
    samples: { ...stats.samples },
    lastTake: { ...stats.lastTake },
    frames: frames && { ...frames },
  };
}

const sameCounts = (a: SampleCounts, b: SampleCounts) =>
  a.recorded === b.recorded && a.interpolated === b.interpolated;
const sameRange = (a: Range | null, b: Range | null) =>
  a === b || (!!a && !!b && a.start === b.start && a.end === b.end);
const sameHealth = (a: FrameHealth | null, b: FrameHealth | null) =>
  a === b || (!!a && !!b && a.failures === b.failures && a.reason === b.reason && a.retryAt === b.retryAt);

export function sameSnapshot(a: EngineSnapshot, b: EngineSnapshot): boolean {
  return (
    a.frame === b.frame &&
    a.playing === b.playing &&
    a.speed === b.speed &&
    a.recording === b.recording &&
    a.source === b.source &&
    a.buffering === b.buffering &&
    a.lateFrames === b.lateFrames &&
    a.stalls === b.stalls &&
    a.stalledMs === b.stalledMs &&
    a.lastSeekMs === b.lastSeekMs &&
    a.maxSeekMs === b.maxSeekMs &&
    sameRange(a.range, b.range) &&
    sameCounts(a.samples, b.samples) &&
    sameCounts(a.lastTake, b.lastTake) &&
    sameHealth(a.frames, b.frames)
  );
}
