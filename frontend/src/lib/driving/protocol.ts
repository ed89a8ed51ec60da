// The Drive page's side of the simulator socket (backend/api/routes/drive_sim.py has the
// protocol and why the server runs the simulator): pure functions and a small client over
// any WebSocket-like object, so the rules are testable without a browser.

import { simDriveSocketUrl } from "../../api/simDrive";

export type DriveState =
  "connecting" | "ready" | "countdown" | "running" | "paused" | "ended" | "saving" | "saved" | "closed";

export interface FrameHeader {
  /** The simulator step this frame shows (it becomes frame k of the drive once driven on). */
  k: number;
  t: number;
  /** The wheels' steering, fraction of θ max (+ right). */
  theta: number;
  /** Metres right of the centreline. */
  lateral: number;
  /** Radians, + when the car points left of the road. */
  heading_error: number;
  wheels_off: number;
  /** Seq of the last steer message the step that made this frame used. */
  ack: number;
  // A drive-along's header: the step that made this frame (null on a frame no step made).
  /** Who steered that step: the only source the page shows who has the wheel from. */
  who?: Steerer | null;
  /** The model's steering and the steering applied, fractions of θ max. */
  model_theta?: number | null;
  applied_theta?: number | null;
  /** The label the step stores, degrees (+ = steer more to the right). */
  correction_deg?: number | null;
  /** The model's forward for that step, ms. */
  model_ms?: number | null;
}

export type Steerer = "model" | "person";

/** The model a drive-along drives with, and the person's takeover rule (hello). */
export interface Pilot {
  id: number;
  name: string;
  round: number | null;
}

export interface TakeoverRule {
  threshold: number;
  hold_s: number;
  nudge_range_deg: number;
}

export interface Hello {
  type: "hello";
  track: string;
  seed: number;
  fps: number;
  countdown_s: number;
  max_seconds: number;
  model: Pilot | null;
  takeover: TakeoverRule | null;
}

export interface StateMessage {
  type: "state";
  state: Exclude<DriveState, "connecting" | "closed">;
  n_frames: number;
  t: number;
  count?: number;
  reason?: string | null;
  drive?: { id: number; name: string; n_frames: number };
}

export interface ErrorMessage {
  type: "error";
  code: string;
  message: string;
  status: number;
  details: { field?: string; message?: string }[];
}

export type ServerMessage = Hello | StateMessage | ErrorMessage;

/** Splits a binary frame message: 4-byte big-endian header length, JSON header, JPEG. */
export function parseFrame(data: ArrayBuffer): { header: FrameHeader; jpeg: Uint8Array<ArrayBuffer> } {
  const view = new DataView(data);
  const n = view.getUint32(0, false);
  const header = JSON.parse(new TextDecoder().decode(new Uint8Array(data, 4, n))) as FrameHeader;
  return { header, jpeg: new Uint8Array(data, 4 + n) };
}

/** The socket's URL for this page's origin (ws: or wss: as the page); with `modelId` a drive-along,
 * and with `taskId` one for that drive-along task of a live round. */
export function driveUrl(
  loc: { protocol: string; host: string },
  projectId: number,
  track: string,
  seed: number,
  modelId: number | null = null,
  taskId: number | null = null,
): string {
  const q = new URLSearchParams({ track, seed: String(seed) });
  if (modelId !== null) q.set("model_id", String(modelId));
  if (taskId !== null) q.set("task", String(taskId));
  return simDriveSocketUrl(loc, projectId, q);
}

/** Whether the person's input asks for the wheel (the server's rule, backseat/sim/drive_along.py:
 * the stick past the threshold or the button held). Only for timing a takeover: who steers is the
 * server's to say, in each frame's header. */
export function asksForWheel(stick: number, button: boolean, threshold: number): boolean {
  return button || Math.abs(stick) > threshold;
}

/** Why a drive ended, in words. */
export function endReason(reason: string | null | undefined): string {
  if (reason === "off_road") return "You left the road.";
  if (reason === "no_progress") return "The car stopped making progress.";
  if (reason === "time_limit") return "Time is up: the longest drive is recorded.";
  return "The drive ended.";
}

/**
 * Input-to-frame latency: from the moment the page read a new stick value (and sent it
 * with its seq) to the moment it drew the first frame the server made with that value
 * (frame.ack >= seq). Also counts frames drawn later than 1.5 steps after the previous one
 * while running: they are shown late, but the server records them at their own step.
 */
export class DriveStats {
  readonly latencies: number[] = [];
  /** Drive-along: from the input that asked for the wheel to the first frame drawn that the
   * server says the person steered (header.who, ack >= that input's seq). */
  readonly takeoverLatencies: number[] = [];
  /** Drive-along: the model's forward per step drawn (header.model_ms), as the server measured it. */
  readonly modelMs: number[] = [];
  framesShown = 0;
  lateFrames = 0;
  /** The last frame drawn. */
  last: FrameHeader | null = null;
  private pending: { seq: number; at: number }[] = [];
  private takeover: { seq: number; at: number } | null = null;
  private lastShown: number | null = null;

  constructor(private readonly stepMs = 50) {}

  sent(seq: number, at: number): void {
    this.pending.push({ seq, at });
    if (this.pending.length > 256) this.pending.shift();
  }

  /** The input sent with `seq` at `at` asked for the wheel while the model had it. */
  takeoverSent(seq: number, at: number): void {
    this.takeover ??= { seq, at };
  }

  /** The input stopped asking for the wheel before any frame answered it. */
  takeoverWithdrawn(): void {
    this.takeover = null;
  }

  /** A frame was drawn at `at`; `running`: the clock was stepping (not a countdown frame). */
  shown(header: Pick<FrameHeader, "ack"> & Partial<FrameHeader>, at: number, running: boolean): void {
    const ack = header.ack;
    this.framesShown++;
    if (typeof header.model_ms === "number") this.modelMs.push(header.model_ms);
    if (this.takeover && header.who === "person" && ack >= this.takeover.seq) {
      this.takeoverLatencies.push(at - this.takeover.at);
      this.takeover = null;
    }
    if (header.k !== undefined) this.last = header as FrameHeader;
    if (running && this.lastShown !== null && at - this.lastShown > 1.5 * this.stepMs) this.lateFrames++;
    this.lastShown = running ? at : null;
    let keep = 0;
    for (const p of this.pending) {
      if (p.seq <= ack) {
        // only the newest input a frame answers: older ones were overtaken before any step used them
        if (!this.pending.some((q) => q.seq > p.seq && q.seq <= ack)) this.latencies.push(at - p.at);
      } else this.pending[keep++] = p;
    }
    this.pending.length = keep;
  }

  /** The clock stopped (pause, countdown): the next frame's gap is not lateness, and an
   * input waiting for a frame is answered only after the countdown, which is no latency. */
  stopped(): void {
    this.lastShown = null;
    this.pending.length = 0;
    this.takeover = null;
  }

  percentile(p: number, of: readonly number[] = this.latencies): number | null {
    if (!of.length) return null;
    const sorted = [...of].sort((a, b) => a - b);
    const i = Math.min(sorted.length - 1, Math.max(0, Math.ceil((p / 100) * sorted.length) - 1));
    return sorted[i] ?? null;
  }
}

/** Whether a newly read stick value is worth a message (a change beyond the axis' noise). */
export function changed(value: number, lastSent: number | null): boolean {
  if (lastSent === null) return true;
  if (value === 0) return lastSent !== 0;
  return Math.abs(value - lastSent) >= 0.002;
}
