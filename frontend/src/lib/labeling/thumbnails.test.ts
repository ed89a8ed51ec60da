import { describe, expect, it } from "vitest";
import { frameAtX, frameX, thumbTiles } from "./thumbnails";

const strip = { every: 2, count: 100, width: 96, height: 54 }; // 200 frames, every 2nd

describe("frameX / frameAtX", () => {
  it("put frame 0 at the left edge and the last at the right, like the cursor", () => {
    expect(frameX(0, 200, 800)).toBe(0);
    expect(frameX(199, 200, 800)).toBe(800);
    expect(frameAtX(frameX(57, 200, 800), 200, 800)).toBe(57);
    expect(frameAtX(-5, 200, 800)).toBe(0);
    expect(frameAtX(9000, 200, 800)).toBe(199);
  });
});

describe("thumbTiles", () => {
  it("fills the width with thumbnails at their aspect", () => {
    const tiles = thumbTiles(strip, 200, 800, 36); // 64 px wide at 36 px high: 12.5 -> 13 tiles
    expect(tiles).toHaveLength(13);
    expect(tiles[0]?.x).toBe(0);
    const last = tiles.at(-1)!;
    expect(last.x + last.w).toBeCloseTo(800);
  });

  it("shows at each tile the thumbnail nearest the frame under its centre", () => {
    const tiles = thumbTiles(strip, 200, 800, 36);
    for (const t of tiles) {
      const centre = frameAtX(t.x + t.w / 2, 200, 800);
      expect(Math.abs(t.frame - centre)).toBeLessThanOrEqual(strip.every / 2);
      expect(t.frame).toBe(t.k * strip.every);
    }
    expect(tiles[0]?.k).toBe(Math.round(frameAtX(tiles[0]!.w / 2, 200, 800) / 2));
    // increasing left to right
    for (let i = 1; i < tiles.length; i++) expect(tiles[i]!.k).toBeGreaterThan(tiles[i - 1]!.k);
  });

  it("never uses more tiles than thumbnails, nor a thumbnail past the strip", () => {
    const few = thumbTiles({ every: 10, count: 3, width: 96, height: 54 }, 25, 2000, 36);
    expect(few.map((t) => t.k)).toEqual([0, 1, 2]);
    expect(few.every((t) => t.frame < 25)).toBe(true);
  });

  it("draws nothing without thumbnails or room", () => {
    expect(thumbTiles({ ...strip, count: 0 }, 200, 800, 36)).toEqual([]);
    expect(thumbTiles(strip, 200, 0, 36)).toEqual([]);
  });
});
