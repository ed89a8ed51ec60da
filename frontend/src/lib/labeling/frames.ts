// Decoded frames for the canvas, fetched in chunks of consecutive frames and
// kept in a window around the playhead: the chunks ahead are fetched and
// decoded before they are due (so 1× never waits on the network). Decoded
// chunks that fall out of that window are kept, least recently used first out,
// within `keepBytes` of decoded pixels, so a seek back to a place seen before
// (the usual "go back and redo") is drawn at once: no fetch, no decode. Before,
// every chunk out of the window was closed, and a warm seek cost a cold one's
// fetch and decode. A seek fetches the chunk under the playhead first.
// A failed fetch is retried with exponential backoff and jitter, for the whole
// cache (not per chunk, not per animation frame): while chunks fail, at most
// `concurrency` requests go out per backoff delay.

import { type BackoffOptions, backoffDelay } from "./backoff";

export type ChunkLoader = (chunk: number, signal: AbortSignal) => Promise<Blob[]>;
export type Decoder = (blob: Blob) => Promise<ImageBitmap>;

export interface FrameCacheOptions {
  nFrames: number;
  chunkSize: number;
  load: ChunkLoader;
  decode?: Decoder;
  /** Chunk fetches at once. */
  concurrency?: number;
  /** Keep decoded chunks this many frames behind the playhead (a step back is instant). */
  keepBehind?: number;
  /** Decoded pixels (width × height × 4 bytes per frame) kept of chunks outside the window. */
  keepBytes?: number;
  /** Retry delays after failed fetches. */
  backoff?: BackoffOptions;
  /** A fetch with no answer after this long is cancelled and counts as failed. */
  timeoutMs?: number;
}

/** Whether chunks are coming: `failures` > 0 while the last fetches failed. */
export interface FrameHealth {
  failures: number;
  /** Why the last fetch failed (e.g. "HTTP 503", "no connection"). */
  reason: string | null;
  /** performance.now() of the next try, or null. */
  retryAt: number | null;
}

export const CHUNK_BACKOFF: BackoffOptions = { baseMs: 500, maxMs: 5000, jitter: 0.5 };

interface Entry {
  state: "loading" | "ready" | "failed";
  frames: (ImageBitmap | null)[];
  abort: AbortController;
  promise: Promise<void>;
  /** When it was last wanted (a tick of the cache), for least-recently-used eviction. */
  used: number;
}

/** Decoded pixels of a chunk's frames. */
function entryBytes(e: Entry): number {
  return e.frames.reduce((n, f) => n + (f ? f.width * f.height * 4 : 0), 0);
}

export class FrameCache {
  private readonly chunks = new Map<number, Entry>();
  private readonly queue: number[] = [];
  private inFlight = 0;
  private readonly o: Required<FrameCacheOptions>;
  private readonly waiters = new Map<number, (() => void)[]>();
  /** Per chunk, the frame a seek waits for: decoded first. */
  private readonly priority = new Map<number, number>();
  /** Called when a chunk finished decoding (the engine redraws if it was waiting). */
  onReady: (chunk: number) => void = () => {};
  private failures = 0;
  private reason: string | null = null;
  private retryAt = 0;
  private retryTimer: ReturnType<typeof setTimeout> | null = null;
  private tick = 0;
  /** Chunks fetched and decoded so far (a seek served from the cache adds none). */
  loads = 0;

  constructor(opts: FrameCacheOptions) {
    this.o = {
      decode: (blob) => createImageBitmap(blob),
      concurrency: 2,
      keepBehind: 200,
      keepBytes: 64 * 1024 * 1024,
      backoff: CHUNK_BACKOFF,
      timeoutMs: 15_000,
      ...opts,
    };
  }

  chunkOf(frame: number): number {
    return Math.floor(frame / this.o.chunkSize);
  }

  get nChunks(): number {
    return Math.ceil(this.o.nFrames / this.o.chunkSize);
  }

  /** The decoded frame, or null while it is not decoded yet (frames of a chunk appear as they decode). */
  get(frame: number): ImageBitmap | null {
    const entry = this.chunks.get(this.chunkOf(frame));
    if (!entry || entry.state === "failed") return null;
    entry.used = ++this.tick;
    return entry.frames[frame % this.o.chunkSize] ?? null;
  }

  /** Resolves when `frame`'s chunk is decoded (or failed). Jumps the queue. */
  ensure(frame: number): Promise<void> {
    const chunk = this.chunkOf(frame);
    this.priority.set(chunk, frame % this.o.chunkSize);
    const entry = this.chunks.get(chunk);
    if (entry) entry.used = ++this.tick;
    if (entry && entry.state !== "loading") return Promise.resolve();
    if (!entry) this.request(chunk, true);
    return new Promise((resolve) => {
      const list = this.waiters.get(chunk) ?? [];
      list.push(resolve);
      this.waiters.set(chunk, list);
    });
  }

  /**
   * Loads the chunks covering [frame, frame + ahead] in order. Of those outside the window,
   * fetches in flight are cancelled and decoded chunks kept within `keepBytes`, the most
   * recently used first.
   */
  prefetch(frame: number, ahead: number): void {
    const first = this.chunkOf(Math.max(0, frame));
    const last = this.chunkOf(Math.min(this.o.nFrames - 1, frame + Math.max(0, ahead)));
    const lowest = this.chunkOf(Math.max(0, frame - this.o.keepBehind));
    const now = ++this.tick;
    const spare: [number, Entry][] = [];
    for (const [chunk, entry] of this.chunks) {
      if (chunk >= lowest && chunk <= last + 1) entry.used = now;
      else if (entry.state === "ready") spare.push([chunk, entry]);
      else this.release(chunk, entry);
    }
    let kept = 0;
    spare.sort((a, b) => b[1].used - a[1].used);
    for (const [chunk, entry] of spare) {
      kept += entryBytes(entry);
      if (kept > this.o.keepBytes) this.release(chunk, entry);
    }
    // Queued chunks that fell out of the window are dropped; the wanted ones go first, in order.
    const wanted: number[] = [];
    for (let c = first; c <= last; c++) if (!this.chunks.has(c)) wanted.push(c);
    const keep = this.queue.filter((c) => c >= first && c <= last && !wanted.includes(c));
    this.queue.length = 0;
    this.queue.push(...wanted, ...keep);
    this.pump();
  }

  /** Chunks decoded now, for the "buffered" display. */
  readyChunks(): number[] {
    return [...this.chunks].filter(([, e]) => e.state === "ready").map(([c]) => c);
  }

  get health(): FrameHealth {
    return { failures: this.failures, reason: this.reason, retryAt: this.failures ? this.retryAt : null };
  }

  /** Try again now (the browser came back online). */
  retryNow(): void {
    this.retryAt = 0;
    this.pump();
  }

  dispose(): void {
    for (const [chunk, entry] of this.chunks) this.release(chunk, entry);
    this.queue.length = 0;
    if (this.retryTimer) clearTimeout(this.retryTimer);
    this.retryTimer = null;
  }

  private request(chunk: number, urgent: boolean): void {
    const i = this.queue.indexOf(chunk);
    if (i >= 0) this.queue.splice(i, 1);
    if (urgent) this.queue.unshift(chunk);
    else this.queue.push(chunk);
    this.pump();
  }

  private pump(): void {
    const wait = this.retryAt - performance.now();
    if (wait > 0) {
      // Backing off: one timer, not a try per prefetch (prefetch runs every animation frame).
      if (!this.retryTimer && this.queue.length) {
        this.retryTimer = setTimeout(() => {
          this.retryTimer = null;
          this.pump();
        }, wait);
      }
      return;
    }
    while (this.inFlight < this.o.concurrency && this.queue.length) {
      const chunk = this.queue.shift() as number;
      if (this.chunks.has(chunk) || chunk < 0 || chunk >= this.nChunks) continue;
      this.start(chunk);
    }
  }

  private start(chunk: number): void {
    const abort = new AbortController();
    const entry: Entry = {
      state: "loading",
      frames: [],
      abort,
      promise: Promise.resolve(),
      used: ++this.tick,
    };
    this.chunks.set(chunk, entry);
    this.inFlight++;
    this.loads++;
    entry.promise = (async () => {
      const timer = setTimeout(() => abort.abort(new Error("no answer")), this.o.timeoutMs);
      try {
        const blobs = await this.o.load(chunk, abort.signal);
        clearTimeout(timer);
        this.failures = 0;
        this.reason = null;
        // The frame a seek waits for starts decoding first; each frame is usable (and the
        // engine redraws) as soon as it is decoded, before the rest of its chunk.
        const first = Math.min(blobs.length - 1, this.priority.get(chunk) ?? 0);
        const order = [...blobs.keys()].sort((a, b) => Math.abs(a - first) - Math.abs(b - first));
        entry.frames = new Array<ImageBitmap | null>(blobs.length).fill(null);
        await Promise.all(
          order.map(async (i) => {
            const bitmap = await this.o.decode(blobs[i] as Blob);
            if (abort.signal.aborted) {
              bitmap.close?.();
              return;
            }
            entry.frames[i] = bitmap;
            if (i === first) this.onReady(chunk);
          }),
        );
        if (abort.signal.aborted) return;
        entry.state = "ready";
      } catch (e) {
        clearTimeout(timer);
        // A failed chunk is forgotten so a prefetch tries it again, after the backoff delay.
        // (A chunk released on purpose, by a seek far away, is no failure.)
        const released = this.chunks.get(chunk) !== entry;
        if (!released) {
          this.chunks.delete(chunk);
          this.failures++;
          this.reason = failureReason(e);
          this.retryAt = performance.now() + backoffDelay(this.failures, this.o.backoff);
        }
        entry.state = "failed";
      } finally {
        this.inFlight--;
        this.waiters.get(chunk)?.forEach((w) => w());
        this.waiters.delete(chunk);
        this.priority.delete(chunk);
        if (entry.state === "ready") this.onReady(chunk);
        this.pump();
      }
    })();
  }

  private release(chunk: number, entry: Entry): void {
    entry.abort.abort();
    entry.frames.forEach((f) => f?.close?.());
    this.chunks.delete(chunk);
  }
}

/** A short reason a person can read, from a failed chunk fetch. */
function failureReason(e: unknown): string {
  const m = e instanceof Error ? e.message : String(e);
  if (/HTTP \d+/.test(m)) return m.match(/HTTP \d+/)?.[0] ?? m;
  if (/no answer/.test(m)) return "no answer from the server";
  if (
    /fetch|network|load failed/i.test(m) ||
    (typeof navigator !== "undefined" && navigator.onLine === false)
  )
    return "no connection to the server";
  return m || "unknown error";
}
