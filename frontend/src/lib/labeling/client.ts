// The labeling app's server calls over the resource clients (src/api/drives.ts, passes.ts,
// me.ts): the only module of the feature that knows response shapes.

import { interventionSpans } from "../../components/Labeling/interventions";
import { drivesApi } from "../../api/drives";
import { meApi } from "../../api/me";
import { passesApi } from "../../api/passes";
import { projectsApi } from "../../api/projects";
import { errorCode, errorMessage } from "../../api/errors";
import type { ChunkIndex, DriveInfo, LabelingApi, PassInfo, QueueItem } from "./api";
import { splitChunk } from "./api";
import { DEFAULT_SETTINGS, type InputSettings, normalizeSettings } from "./mapping";
import type { PostResult } from "./sender";
import type { Batch } from "./store";
import type { ThumbStrip } from "./thumbnails";

/** Throws the API's error (with its message) when a call failed. */
function must<T>(result: { data?: T; error?: unknown; response: Response }, what: string): T {
  if (result.data !== undefined) return result.data;
  throw new Error(`${what}: ${errorMessage(result.error, `HTTP ${result.response.status}`)}`);
}

/** The server's input settings (snake_case, the fields it validates) to and from ours. */
type ServerInput = {
  device?: string;
  axis?: number;
  invert?: boolean;
  dead_zone?: number;
  gain?: number;
  range_deg?: number;
  takeover_threshold?: number;
  takeover_hold_s?: number;
  takeover_button?: number;
};

function toServerInput(s: InputSettings): Required<ServerInput> & { device: "gamepad" } {
  return {
    device: "gamepad",
    axis: Math.min(15, s.axis),
    invert: s.invert,
    dead_zone: s.deadZone,
    gain: s.gain,
    range_deg: Math.min(90, s.rangeDeg),
    takeover_threshold: s.takeoverThreshold,
    takeover_hold_s: s.takeoverHoldS,
    takeover_button: s.takeoverButton,
  };
}

/** The batch result's status, classified for the sender (sender.ts). */
export function classify(status: number, body: unknown, batch: Batch): PostResult {
  if (status >= 200 && status < 300) return { kind: "ok" };
  const code = errorCode(body);
  if (status === 409 && code === "seq_conflict") return { kind: "renumber", seq: batch.seq + 1 };
  // 401: the middleware sends the browser to the login page; the buffer waits in IndexedDB.
  if (status === 401 || status === 408 || status === 429 || status >= 500) {
    return { kind: "retry", reason: `HTTP ${status}` };
  }
  return { kind: "rejected", reason: errorMessage(body, `HTTP ${status}`) };
}

export const labelingApi: LabelingApi & {
  openPassFor(
    driveId: number,
    s: InputSettings,
    knows: (passId: number) => Promise<boolean>,
  ): Promise<PassInfo>;
} = {
  async queue(): Promise<QueueItem[]> {
    const [queue, projects] = await Promise.all([meApi.queue(), projectsApi.list()]);
    const names = new Map((projects.data?.items ?? []).map((p) => [p.id, p.name]));
    return must(queue, "your queue").items.map((item) => ({
      driveId: item.drive.id,
      name: item.drive.name,
      project: names.get(item.drive.project_id) ?? `project ${item.drive.project_id}`,
      nFrames: item.drive.n_frames,
      fps: item.drive.fps,
      durationS: item.drive.duration_s,
      labeledFrames: item.labeled_frames,
      completed: item.completed,
      reviewStatus: item.review_status ?? null,
      reviewComment: item.review_comment ?? "",
      syntheticLabels: item.synthetic_labels ?? false,
    }));
  },

  async drive(driveId: number): Promise<DriveInfo> {
    const d = must(await drivesApi.get(driveId), `drive ${driveId}`);
    const times = new Float64Array(d.n_frames);
    const theta = new Float32Array(d.n_frames);
    const page = 20000;
    for (let start = 0; start < d.n_frames; start += page) {
      const r = must(await drivesApi.frames(driveId, start, page), `drive ${driveId} telemetry`);
      for (const f of r.items) {
        times[f.index] = f.t;
        theta[f.index] = f.theta;
      }
    }
    return {
      id: d.id,
      projectId: d.project_id,
      name: d.name,
      nFrames: d.n_frames,
      fps: d.fps || 20,
      thetaMaxDeg: d.theta_max_deg,
      hasImages: d.has_images,
      times,
      theta,
      interventions: interventionSpans(d.meta, d.n_frames),
    };
  },

  async chunkIndex(driveId: number): Promise<ChunkIndex> {
    const r = must(await drivesApi.chunks(driveId), "frame index");
    return {
      chunkFrames: r.chunk_frames,
      chunks: r.chunks.map((c) => ({ index: c.index, start: c.start, count: c.count, offsets: c.offsets })),
    };
  },

  async chunk(driveId: number, chunk: number, index: ChunkIndex, signal: AbortSignal): Promise<Blob[]> {
    const meta = index.chunks[chunk];
    if (!meta) throw new Error(`chunk ${chunk} is not in the index`);
    const r = await drivesApi.chunk(driveId, chunk, signal);
    if (!r.response.ok || !r.data) throw new Error(`chunk ${chunk}: HTTP ${r.response.status}`);
    return splitChunk(r.data as ArrayBuffer, meta.offsets);
  },

  async openPass(driveId: number, device: Record<string, unknown>, rangeDeg: number): Promise<PassInfo> {
    const body = {
      device: { ...toServerInput({ ...DEFAULT_SETTINGS, rangeDeg }), ...device } as ReturnType<
        typeof toServerInput
      >,
    };
    const p = must(await drivesApi.openPass(driveId, body), "start a labeling pass");
    return { passId: p.id, nextSeq: 0, rangeDeg: p.range_deg ?? rangeDeg };
  },

  /**
   * The pass to label in: this annotator's latest open pass with the same device range if
   * this browser has sent batches on it (so our seq numbers continue the server's),
   * else a new pass (a later pass supersedes an earlier one frame by frame).
   */
  async openPassFor(
    driveId: number,
    s: InputSettings,
    knows: (passId: number) => Promise<boolean>,
  ): Promise<PassInfo> {
    const list = must(await drivesApi.myPasses(driveId), "your passes");
    const range = toServerInput(s).range_deg;
    const open = list.items
      .filter((p) => p.completed_at === null && p.source === "app" && p.range_deg === range)
      .at(-1);
    if (open && (await knows(open.id))) return { passId: open.id, nextSeq: 0, rangeDeg: range };
    const p = must(await drivesApi.openPass(driveId, { device: toServerInput(s) }), "start a labeling pass");
    return { passId: p.id, nextSeq: 0, rangeDeg: p.range_deg ?? range };
  },

  async postBatch(batch: Batch, signal?: AbortSignal): Promise<PostResult> {
    const { response, error } = await passesApi.postBatch(
      batch.passId,
      {
        batch_id: batch.clientBatchId,
        seq: batch.seq,
        take: batch.take ?? null,
        samples: batch.samples.map((x) => ({ frame: x.frame, c_deg: x.c, client_t: x.t / 1000 })),
      },
      signal,
    );
    return classify(response.status, error, batch);
  },

  async corrections(driveId: number, nFrames: number, username: string): Promise<Float32Array> {
    const labels = await drivesApi.labels(driveId);
    const out = new Float32Array(nFrames).fill(Number.NaN);
    const mine = must(labels, "your labels").annotators[username] ?? [];
    mine.forEach((c, i) => {
      if (c !== null && i < nFrames) out[i] = c;
    });
    return out;
  },

  async feedback(driveId: number, nFrames: number): Promise<Float32Array> {
    const out = new Float32Array(nFrames).fill(Number.NaN);
    const r = await drivesApi.feedback(driveId);
    for (const item of r.data?.items ?? []) if (item.frame < nFrames) out[item.frame] = item.f;
    return out;
  },

  async loadSettings(): Promise<unknown> {
    const [input, extra] = await Promise.all([meApi.inputSettings(), meApi.settings()]);
    const i: ServerInput = input.data ?? {};
    const labeling = ((extra.data?.settings ?? {}) as Record<string, unknown>).labeling ?? {};
    return normalizeSettings({
      ...(labeling as object),
      axis: i.axis,
      invert: i.invert,
      deadZone: i.dead_zone,
      gain: i.gain,
      rangeDeg: i.range_deg,
      takeoverThreshold: i.takeover_threshold,
      takeoverHoldS: i.takeover_hold_s,
      takeoverButton: i.takeover_button,
    });
  },

  async saveSettings(settings: unknown): Promise<void> {
    const s = normalizeSettings(settings);
    must(await meApi.saveInputSettings(toServerInput(s)), "save input settings");
    // What the server's input schema has no field for: the calibration, the chosen device and the key ramp.
    must(
      await meApi.saveSettings({
        settings: {
          labeling: { deviceId: s.deviceId, calibration: s.calibration, keyRampPerS: s.keyRampPerS },
        },
      }),
      "save calibration",
    );
  },
};

/** A revert or clear of the caller's labels on frames [start, end], or an undo of one. */
export interface LabelEdit {
  kind: string;
  start: number;
  end: number;
  changedFrames: number;
}

export const labelEdits = {
  /** Revert (each frame back to its previous label) or clear the caller's labels on [start, end]. */
  async edit(driveId: number, kind: "revert" | "clear", start: number, end: number): Promise<LabelEdit> {
    const r = must(
      await drivesApi.editLabels(driveId, { kind, start, end }),
      kind === "clear" ? "clear the range" : "undo",
    );
    return { kind: r.kind, start: r.start, end: r.end, changedFrames: r.changed_frames };
  },

  /**
   * The frames of the caller's last take on the drive that still holds labels (the server's
   * record of the batches each take sent), or null: rebuilds "Undo last take" after a reload.
   */
  async lastTake(driveId: number): Promise<{ take: number; start: number; end: number } | null> {
    const r = must(await drivesApi.takes(driveId), "your takes");
    const t = r.items.find((x) => x.current_frames > 0);
    return t ? { take: t.take, start: t.start, end: t.end } : null;
  },

  /** Undo the caller's last revert or clear on the drive. */
  async undo(driveId: number): Promise<LabelEdit> {
    const r = must(await drivesApi.undoEdit(driveId), "undo");
    return { kind: r.kind, start: r.start, end: r.end, changedFrames: r.changed_frames };
  },
};

// The timeline's thumbnail strip and completing a pass (were components/Labeling/extras.ts).

/** The drive's thumbnail strip from its chunk index (null: telemetry-only or no strip). */
export async function thumbnailStrip(driveId: number): Promise<ThumbStrip | null> {
  const r = await drivesApi.chunks(driveId);
  const t = r.data?.thumbnails;
  return t && t.count > 0
    ? { url: t.url, every: t.every, count: t.count, width: t.width, height: t.height }
    : null;
}

/** When the caller last completed a pass of this drive (ISO time), or null. */
export async function completedAt(driveId: number): Promise<string | null> {
  const r = await drivesApi.myPasses(driveId);
  const done = (r.data?.items ?? []).map((p) => p.completed_at).filter((t): t is string => !!t);
  return done.sort().at(-1) ?? null;
}

/** Marks the pass complete: the drive counts as done in the queue and on the team dashboard. */
export async function completePass(passId: number): Promise<string> {
  const r = await passesApi.complete(passId);
  if (!r.data) throw new Error(errorMessage(r.error, `HTTP ${r.response.status}`));
  return r.data.completed_at ?? new Date().toISOString();
}
