// Every server call of the labeling app, in one module over the typed client
// (src/api/client.ts), so the components never see URLs or response shapes.
// (Filled in against the backend's routes; see the types below for what the UI needs.)

import type { Batch } from "./store";
import type { PostResult } from "./sender";

export interface QueueItem {
  driveId: number;
  name: string;
  project: string;
  nFrames: number;
  fps: number;
  durationS: number;
  labeledFrames: number;
  /** Completed and not sent back by a reviewer. */
  completed: boolean;
  reviewStatus: "approved" | "rejected" | null;
  reviewComment: string;
  /** The synthetic backseat driver has labeled the drive too. */
  syntheticLabels: boolean;
}

export interface DriveInfo {
  id: number;
  projectId: number;
  name: string;
  nFrames: number;
  fps: number;
  thetaMaxDeg: number;
  hasImages: boolean;
  times: Float64Array;
  theta: Float32Array;
  /** Frames where the person took over from the car's pilot, [start, end) (none: not a pilot's drive). */
  interventions?: [number, number][];
}

export interface ChunkIndex {
  chunkFrames: number;
  chunks: { index: number; start: number; count: number; offsets: number[] }[];
}

export interface PassInfo {
  passId: number;
  /** The seq the next batch of this pass takes, by the server's count. */
  nextSeq: number;
  rangeDeg: number;
}

export interface LabelingApi {
  queue(): Promise<QueueItem[]>;
  drive(driveId: number): Promise<DriveInfo>;
  chunkIndex(driveId: number): Promise<ChunkIndex>;
  chunk(driveId: number, chunk: number, index: ChunkIndex, signal: AbortSignal): Promise<Blob[]>;
  openPass(driveId: number, device: Record<string, unknown>, rangeDeg: number): Promise<PassInfo>;
  postBatch(batch: Batch, signal?: AbortSignal): Promise<PostResult>;
  /** `username`'s current corrections in degrees per frame (NaN = unlabeled). */
  corrections(driveId: number, nFrames: number, username: string): Promise<Float32Array>;
  /** Feedback per frame (NaN = none yet). */
  feedback(driveId: number, nFrames: number): Promise<Float32Array>;
  loadSettings(): Promise<unknown>;
  saveSettings(settings: unknown): Promise<void>;
}

/** Splits a chunk (consecutive JPEGs concatenated) into one Blob per frame by the index's offsets. */
export function splitChunk(bytes: ArrayBuffer, offsets: number[], type = "image/jpeg"): Blob[] {
  const out: Blob[] = [];
  for (let i = 0; i + 1 < offsets.length; i++) {
    out.push(new Blob([bytes.slice(offsets[i] as number, offsets[i + 1] as number)], { type }));
  }
  return out;
}
