import { describe, expect, it } from "vitest";
import { FrameCache } from "./frames";

/** A loader that records requests, with blobs whose text is the frame number. */
function setup(nFrames = 100, chunkSize = 10, keepBytes = 0) {
  const requested: number[] = [];
  const decoded: string[] = [];
  const cache = new FrameCache({
    nFrames,
    chunkSize,
    concurrency: 1,
    keepBehind: 10,
    keepBytes,
    load: async (chunk) => {
      requested.push(chunk);
      const n = Math.min(chunkSize, nFrames - chunk * chunkSize);
      return Array.from({ length: n }, (_, i) => new Blob([String(chunk * chunkSize + i)]));
    },
    decode: async (blob) => {
      const text = await blob.text();
      decoded.push(text);
      return { width: 1, height: 1, close() {}, text } as unknown as ImageBitmap;
    },
  });
  return { cache, requested, decoded };
}

const settle = (ms = 10) => new Promise((r) => setTimeout(r, ms));

describe("FrameCache", () => {
  it("prefetches the chunks ahead in order and releases those far behind", async () => {
    const { cache, requested } = setup();
    cache.prefetch(0, 25);
    await settle();
    expect(requested).toEqual([0, 1, 2]);
    expect(cache.get(25)).not.toBeNull();
    cache.prefetch(50, 5);
    await settle();
    expect(requested).toEqual([0, 1, 2, 5]);
    expect(cache.get(5)).toBeNull(); // released: more than keepBehind frames back
    expect(cache.readyChunks().sort()).toEqual([5]);
  });

  it("serves a seek back to a chunk seen before from the cache: no second fetch or decode", async () => {
    const { cache, requested, decoded } = setup(100, 10, 1024);
    cache.prefetch(3, 5);
    await cache.ensure(3);
    cache.prefetch(52, 5); // far away: chunk 0 leaves the playback window
    await cache.ensure(52);
    expect(requested).toEqual([0, 5]);
    const decodes = decoded.length;
    await cache.ensure(3); // the seek back
    cache.prefetch(3, 5);
    await settle();
    expect((cache.get(3) as unknown as { text: string }).text).toBe("3");
    expect(requested).toEqual([0, 5]);
    expect(decoded.length).toBe(decodes);
    expect(cache.loads).toBe(2);
  });

  it("drops the least recently used chunks outside the window past keepBytes", async () => {
    // a test frame is 1×1 pixels (4 bytes): 40 bytes a chunk, so two spare chunks fit in 80
    const { cache, requested } = setup(100, 10, 80);
    for (const frame of [0, 20, 40, 60]) {
      cache.prefetch(frame, 5);
      await cache.ensure(frame);
    }
    cache.prefetch(60, 5); // spare now: chunks 4 and 2 (the most recent), chunk 0 dropped
    expect(cache.get(0)).toBeNull();
    expect(cache.get(25)).not.toBeNull();
    expect(cache.get(45)).not.toBeNull();
    await cache.ensure(5);
    expect(requested).toEqual([0, 2, 4, 6, 0]);
  });

  it("loads a seek target first and decodes its frame before the rest of the chunk", async () => {
    const { cache, requested, decoded } = setup();
    cache.prefetch(0, 30);
    const seek = cache.ensure(77);
    await seek;
    expect(requested[1]).toBe(7); // jumped the queue behind the chunk already in flight
    expect(decoded.indexOf("77")).toBeLessThan(decoded.indexOf("70"));
    expect((cache.get(77) as unknown as { text: string }).text).toBe("77");
  });

  it("retries a failed chunk after a backoff delay, not on every prefetch", async () => {
    let fail = true;
    let requests = 0;
    const cache = new FrameCache({
      nFrames: 40,
      chunkSize: 10,
      backoff: { baseMs: 300, maxMs: 400, jitter: 0 },
      load: async () => {
        requests++;
        if (fail) throw new Error("chunk 0: HTTP 503");
        return [new Blob(["0"])];
      },
      decode: async () => ({ width: 1, height: 1, close() {} }) as unknown as ImageBitmap,
    });
    cache.prefetch(0, 35);
    await settle();
    // Both fetches at once failed; prefetches every animation frame start none during the delay.
    expect(requests).toBe(2);
    expect(cache.health).toMatchObject({ failures: 2, reason: "HTTP 503" });
    for (let i = 0; i < 10; i++) {
      cache.prefetch(0, 35);
      await settle(2);
    }
    expect(requests).toBe(2);
    await settle(450); // the delay (400 ms, capped) is over: the timer tries again by itself
    expect(requests).toBeGreaterThan(2);
    fail = false;
    cache.retryNow();
    await settle();
    cache.prefetch(0, 35);
    await settle();
    expect(cache.get(0)).not.toBeNull();
    expect(cache.health.failures).toBe(0);
  });
});
