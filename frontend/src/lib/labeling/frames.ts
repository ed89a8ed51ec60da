// Decoded frames for the canvas, fetched in chunks of consecutive frames and
// kept in a window around the playhead: the chunks ahead are fetched and
// decoded before they are due (so 1× never waits on the network), those far
// behind are released. A seek fetches the chunk under the playhead first.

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
}

interface Entry {
  state: "loading" | "ready" | "failed";
  frames: (ImageBitmap | null)[];
  abort: AbortController;
  promise: Promise<void>;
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

  constructor(opts: FrameCacheOptions) {
    this.o = {
      decode: (blob) => createImageBitmap(blob),
      concurrency: 2,
      keepBehind: 200,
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
    return entry.frames[frame % this.o.chunkSize] ?? null;
  }

  /** Resolves when `frame`'s chunk is decoded (or failed). Jumps the queue. */
  ensure(frame: number): Promise<void> {
    const chunk = this.chunkOf(frame);
    this.priority.set(chunk, frame % this.o.chunkSize);
    const entry = this.chunks.get(chunk);
    if (entry && entry.state !== "loading") return Promise.resolve();
    if (!entry) this.request(chunk, true);
    return new Promise((resolve) => {
      const list = this.waiters.get(chunk) ?? [];
      list.push(resolve);
      this.waiters.set(chunk, list);
    });
  }

  /** Loads the chunks covering [frame, frame + ahead] in order; releases those outside the window. */
  prefetch(frame: number, ahead: number): void {
    const first = this.chunkOf(Math.max(0, frame));
    const last = this.chunkOf(Math.min(this.o.nFrames - 1, frame + Math.max(0, ahead)));
    const lowest = this.chunkOf(Math.max(0, frame - this.o.keepBehind));
    for (const [chunk, entry] of this.chunks) {
      if (chunk < lowest || chunk > last + 1) this.release(chunk, entry);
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

  dispose(): void {
    for (const [chunk, entry] of this.chunks) this.release(chunk, entry);
    this.queue.length = 0;
  }

  private request(chunk: number, urgent: boolean): void {
    const i = this.queue.indexOf(chunk);
    if (i >= 0) this.queue.splice(i, 1);
    if (urgent) this.queue.unshift(chunk);
    else this.queue.push(chunk);
    this.pump();
  }

  private pump(): void {
    while (this.inFlight < this.o.concurrency && this.queue.length) {
      const chunk = this.queue.shift() as number;
      if (this.chunks.has(chunk) || chunk < 0 || chunk >= this.nChunks) continue;
      this.start(chunk);
    }
  }

  private start(chunk: number): void {
    const abort = new AbortController();
    const entry: Entry = { state: "loading", frames: [], abort, promise: Promise.resolve() };
    this.chunks.set(chunk, entry);
    this.inFlight++;
    entry.promise = (async () => {
      try {
        const blobs = await this.o.load(chunk, abort.signal);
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
      } catch {
        // A failed chunk is forgotten so the next prefetch tries it again.
        if (this.chunks.get(chunk) === entry) this.chunks.delete(chunk);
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
