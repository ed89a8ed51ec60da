// Sends the buffered samples to the server, at least every second, through the
// idempotent batch API; on failure keeps them and retries with backoff.
//
// The page hands samples to `add()`, which writes them to the buffer in as few IndexedDB
// transactions as it can: at most one write is in flight, and whatever comes meanwhile goes
// in the next one. (One transaction per animation frame, as before, queued faster than a
// loaded machine commits them: the sender's own transactions waited behind that queue, sends
// came 3-18 s apart and the badge climbed to 900 unsent samples.) A tick starts every
// `intervalMs` counted from the start of the last one, and each round of a flush costs
// three transactions (wait for the write in flight, cut, ack) beside the POST, so while
// playing a sample waits at most about two intervals for its send.
//
// Outcomes of one POST, as `post` reports them:
// - "ok": stored (or already stored: a retried batch id is idempotent), drop it;
// - "retry": offline, timeout, 401 (logged out), 429 or 5xx: keep it, back off;
// - "renumber": the sequence number was taken by a batch from another tab:
//   the same batch id goes again under the next free number;
// - "rejected": the server refused the batch for good (a 4xx naming a bad
//   field). It stays in the buffer so nothing is silently lost, the sender
//   stops, and the UI shows the server's message.

import { readableError } from "../../api/errors";
import { backoffDelay, type BackoffOptions, DEFAULT_BACKOFF } from "./backoff";
import type { Sample } from "./sampler";
import type { Batch, SampleStore, Scope } from "./store";
import { scopeKey } from "./store";

export type PostResult =
  | { kind: "ok" }
  | { kind: "retry"; reason: string }
  | { kind: "rejected"; reason: string }
  /** The seq was taken by another batch (another tab on the same pass): resend under `seq`. */
  | { kind: "renumber"; seq: number };

export interface SenderStatus {
  /** Samples in the buffer (pending + unacknowledged batches). */
  buffered: number;
  /** "saved": nothing buffered; "saving": buffered, the last try worked; "unsaved": the last try failed. */
  state: "saved" | "saving" | "unsaved" | "rejected";
  /** Why the last try failed. */
  reason: string | null;
  /** When the next retry is due (ms since the epoch), while unsaved. */
  retryAt: number | null;
  failures: number;
}

export interface Timers {
  now: () => number;
  setTimeout: (fn: () => void, ms: number) => unknown;
  clearTimeout: (handle: unknown) => void;
}

export interface SenderOptions {
  store: SampleStore;
  /** Posts one batch; `signal` aborts it when it takes longer than `timeoutMs`. */
  post: (batch: Batch, signal: AbortSignal) => Promise<PostResult>;
  onStatus?: (status: SenderStatus) => void;
  intervalMs?: number;
  /** A POST with no answer by then counts as failed (retried under the same batch id). */
  timeoutMs?: number;
  maxBatch?: number;
  backoff?: BackoffOptions;
  timers?: Timers;
  newId?: () => string;
  random?: () => number;
}

const realTimers: Timers = {
  now: () => Date.now(),
  setTimeout: (fn, ms) => setTimeout(fn, ms),
  clearTimeout: (h) => clearTimeout(h as ReturnType<typeof setTimeout>),
};

export function newBatchId(): string {
  return crypto.randomUUID();
}

export class SampleSender {
  private readonly o: Required<Omit<SenderOptions, "onStatus">> & Pick<SenderOptions, "onStatus">;
  private timer: unknown = null;
  private running = false;
  private flushing: Promise<void> | null = null;
  // Not "saved" until the first flush has looked in the buffer: after a reload or a new login
  // it may still hold samples of the last session, and the page must not say all is saved.
  private status: SenderStatus = { buffered: 0, state: "saving", reason: null, retryAt: null, failures: 0 };
  private readonly listeners = new Set<() => void>();
  /** Calls of added(): a count of the buffer read before the last one may miss its samples. */
  private adds = 0;
  /** Samples given to add() not yet written to the buffer, per scope and frame (the newest wins). */
  private queued = new Map<string, { scope: Scope; samples: Map<number, Sample> }>();
  /** The buffer write in flight (add()), if any, and why the last one failed. */
  private writing: Promise<void> | null = null;
  private writeError: string | null = null;
  /** add() calls so far, and how many of them the buffer holds (for written()). */
  private queuedGen = 0;
  private writtenGen = 0;
  /** Whether a flush has read the buffer's count once (what an earlier page left there). */
  private counted = false;

  constructor(opts: SenderOptions) {
    this.o = {
      intervalMs: 1000,
      timeoutMs: 10_000,
      maxBatch: 500,
      backoff: DEFAULT_BACKOFF,
      timers: realTimers,
      newId: newBatchId,
      random: Math.random,
      ...opts,
    };
  }

  get current(): SenderStatus {
    return this.status;
  }

  /**
   * Calls `listener` when the status changed (for useSyncExternalStore with getSnapshot): the
   * save badge re-renders on its own, not the page around it, as samples are added.
   */
  readonly subscribe = (listener: () => void): (() => void) => {
    this.listeners.add(listener);
    return () => this.listeners.delete(listener);
  };

  readonly getSnapshot = (): SenderStatus => this.status;

  /** Starts sending: at once (a reload resends what the last page left), then every interval. */
  start(): void {
    if (this.running) return;
    this.running = true;
    this.schedule(0);
  }

  stop(): void {
    this.running = false;
    if (this.timer !== null) this.o.timers.clearTimeout(this.timer);
    this.timer = null;
  }

  /** Counts samples just put in the buffer, so the page never says "saved" while they wait for the next send. */
  added(n: number): void {
    if (n <= 0) return;
    this.adds++;
    const state = this.status.state === "saved" ? "saving" : this.status.state;
    this.update({ buffered: this.status.buffered + n, state });
  }

  /**
   * Puts samples in the buffer (IndexedDB) and counts them. Writes are grouped: one
   * transaction at a time, holding everything that came while the last one ran.
   */
  add(scope: Scope, samples: Sample[]): void {
    if (samples.length === 0) return;
    const key = scopeKey(scope);
    let q = this.queued.get(key);
    if (!q) {
      q = { scope, samples: new Map() };
      this.queued.set(key, q);
    }
    for (const x of samples) q.samples.set(x.frame, x);
    this.queuedGen++;
    this.added(samples.length);
    if (!this.writing && this.writeError === null) this.startWrite();
  }

  /**
   * Writes what add() has queued so far (waiting for the write in flight first); resolves
   * true once it is all in the buffer, false when a write failed (kept for the next try).
   */
  async written(): Promise<boolean> {
    const want = this.queuedGen;
    while (this.writtenGen < want) {
      await (this.writing ?? this.startWrite()); // (also retries a failed write)
      if (this.writeError !== null) return false;
    }
    return true;
  }

  /** Starts a write of everything queued; when it is done, the next one if more came meanwhile. */
  private startWrite(): Promise<void> {
    const p: Promise<void> = this.writeOnce().then(() => {
      if (this.writing !== p) return;
      this.writing = this.queued.size > 0 && this.writeError === null ? this.startWrite() : null;
    });
    this.writing = p;
    return p;
  }

  /** One transaction per scope with everything queued. */
  private async writeOnce(): Promise<void> {
    const gen = this.queuedGen;
    const groups = [...this.queued.values()];
    this.queued.clear();
    this.writeError = null;
    for (const [i, g] of groups.entries()) {
      try {
        await this.o.store.add(g.scope, [...g.samples.values()]);
      } catch (e) {
        // Keep what could not be written, under anything newer that came meanwhile.
        for (const rest of groups.slice(i)) {
          const key = scopeKey(rest.scope);
          const now = this.queued.get(key);
          if (!now) this.queued.set(key, rest);
          else for (const [f, x] of rest.samples) if (!now.samples.has(f)) now.samples.set(f, x);
        }
        this.writeError = `could not write the local buffer: ${readableError(e)}`;
        this.update({ state: "unsaved", reason: this.writeError });
        return;
      }
    }
    this.writtenGen = gen;
  }

  /** Try now (coming back online, leaving the page), ignoring the backoff. */
  nudge(): void {
    if (!this.running || this.status.state === "rejected") return;
    this.schedule(0);
  }

  /** Sends everything that is buffered now; resolves when done or when a try failed. */
  flush(): Promise<void> {
    if (!this.flushing) {
      this.flushing = this.sendAll().finally(() => {
        this.flushing = null;
      });
    }
    return this.flushing;
  }

  private schedule(ms: number): void {
    if (!this.running) return;
    if (this.timer !== null) this.o.timers.clearTimeout(this.timer);
    this.timer = this.o.timers.setTimeout(() => {
      this.timer = null;
      void this.tick();
    }, ms);
  }

  private async tick(): Promise<void> {
    const started = this.o.timers.now();
    let delay = this.o.intervalMs;
    try {
      await this.flush();
      // The next tick an interval after this one started, not after it ended: a slow flush
      // (a POST of 250 ms, a loaded IndexedDB) must not stretch the time between sends.
      delay = Math.max(0, this.o.intervalMs - (this.o.timers.now() - started));
      if (this.status.state === "unsaved" && this.status.retryAt !== null) {
        delay = Math.max(0, this.status.retryAt - this.o.timers.now());
      }
    } catch (e) {
      this.update({ state: "unsaved", reason: readableError(e) });
    }
    if (this.status.state !== "rejected") this.schedule(delay);
  }

  private async sendAll(): Promise<void> {
    const { store } = this.o;
    let renumbers = 0;
    // Samples handed to add() so far go in this flush (a failed write: the status says so,
    // the next tick tries again).
    if (!(await this.written())) return;
    // Show what waits in the buffer (also what a previous page left) before the first answer.
    if (!this.counted) {
      await this.refreshCount();
      this.counted = true;
    }
    // Unacknowledged batches are read once per flush (and after a renumber); after that only
    // this flush cuts batches, so the next round goes straight to cutting what is in the
    // buffer (samples still being written go in the round after, or the next tick).
    let readBatches = true;
    outer: for (;;) {
      let batches = readBatches ? await store.batches() : [];
      readBatches = false;
      if (batches.length === 0) {
        const cut = await store.cutBatch(this.o.maxBatch, this.o.newId);
        if (!cut) break;
        batches = [cut];
      }
      for (const batch of batches) {
        const result = await this.postWithTimeout(batch);
        if (result.kind === "ok") {
          await store.ack(batch.clientBatchId);
          const buffered = Math.max(0, this.status.buffered - batch.samples.length);
          this.update({ state: "saving", buffered, reason: null, retryAt: null, failures: 0 });
          continue;
        }
        if (result.kind === "renumber" && renumbers++ < 5) {
          await store.renumber(batch.clientBatchId, result.seq);
          readBatches = true;
          continue outer;
        }
        if (result.kind === "renumber" || result.kind === "rejected") {
          const reason =
            result.kind === "rejected" ? result.reason : `seq ${result.seq} conflict keeps recurring`;
          this.update({ state: "rejected", reason, retryAt: null });
          await this.refreshCount();
          return;
        }
        const failures = this.status.failures + 1;
        const wait = backoffDelay(failures, this.o.backoff, this.o.random);
        this.update({
          state: "unsaved",
          reason: result.reason,
          failures,
          retryAt: this.o.timers.now() + wait,
        });
        await this.refreshCount();
        return;
      }
    }
    await this.refreshCount();
    if (this.status.buffered === 0) this.update({ state: "saved", reason: null, retryAt: null, failures: 0 });
  }

  /**
   * One POST, given up after `timeoutMs`. Without this a request that never gets an answer
   * (packets silently dropped, a half-open connection: the browser still says online)
   * kept the flush waiting forever: the page said "Saving…" instead of "Unsaved" and no
   * later batch was sent until the browser itself gave up, minutes later. Giving up is
   * safe: the retry resends the same batch id, which the server stores once.
   */
  private async postWithTimeout(batch: Batch): Promise<PostResult> {
    const ctrl = new AbortController();
    let timer: unknown = null;
    const timeout = new Promise<PostResult>((resolve) => {
      timer = this.o.timers.setTimeout(() => {
        ctrl.abort();
        resolve({ kind: "retry", reason: `no answer in ${Math.round(this.o.timeoutMs / 1000)} s` });
      }, this.o.timeoutMs);
    });
    try {
      return await Promise.race([this.o.post(batch, ctrl.signal), timeout]);
    } catch (e) {
      return { kind: "retry", reason: readableError(e) };
    } finally {
      this.o.timers.clearTimeout(timer);
    }
  }

  private async refreshCount(): Promise<void> {
    const adds = this.adds;
    const n = await this.o.store.count();
    // Samples added while the count was read may be missing from it (its transaction came
    // first): keep the figure added() raised, so the page never says "saved" over them.
    if (this.adds === adds) this.update({ buffered: n });
  }

  private update(patch: Partial<SenderStatus>): void {
    const old = this.status;
    this.status = { ...old, ...patch };
    this.o.onStatus?.(this.status);
    const changed = (Object.keys(patch) as (keyof SenderStatus)[]).some((k) => old[k] !== patch[k]);
    if (changed) for (const listener of this.listeners) listener();
  }
}
