import { describe, expect, it } from "vitest";
import { FrameCache } from "./frames";

/** A loader that records requests, with blobs whose text is the frame number. */
function setup(nFrames = 100, chunkSize = 10) {
  const requested: number[] = [];
  const decoded: string[] = [];
  const cache = new FrameCache({
    nFrames,
    chunkSize,
    concurrency: 1,
    keepBehind: 10,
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

const settle = () => new Promise((r) => setTimeout(r, 10));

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

  it("loads a seek target first and decodes its frame before the rest of the chunk", async () => {
    const { cache, requested, decoded } = setup();
    cache.prefetch(0, 30);
    const seek = cache.ensure(77);
    await seek;
    expect(requested[1]).toBe(7); // jumped the queue behind the chunk already in flight
    expect(decoded.indexOf("77")).toBeLessThan(decoded.indexOf("70"));
    expect((cache.get(77) as unknown as { text: string }).text).toBe("77");
  });

  it("forgets a failed chunk so the next prefetch tries again", async () => {
    let fail = true;
    const cache = new FrameCache({
      nFrames: 10,
      chunkSize: 10,
      load: async () => {
        if (fail) throw new Error("offline");
        return [new Blob(["0"])];
      },
      decode: async () => ({ width: 1, height: 1, close() {} }) as unknown as ImageBitmap,
    });
    cache.prefetch(0, 0);
    await settle();
    expect(cache.get(0)).toBeNull();
    fail = false;
    cache.prefetch(0, 0);
    await settle();
    expect(cache.get(0)).not.toBeNull();
  });
});
