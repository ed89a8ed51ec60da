// The timeline's thumbnail strip: the server's one JPEG of thumbnails side by side
// (thumbnail k shows frame k * every, each `width` × `height` px; GET /api/drives/{id}/chunks)
// laid under the timeline so each tile sits where its frame is on the timeline.

export interface ThumbStrip {
  url: string;
  every: number;
  count: number;
  width: number;
  height: number;
}

export interface Tile {
  /** Which thumbnail of the strip (its source x is k * width). */
  k: number;
  /** The frame that thumbnail shows. */
  frame: number;
  /** Where to draw it, in CSS px from the timeline's left edge. */
  x: number;
  w: number;
}

/** The timeline's x (CSS px) of `frame`, as Timeline.tsx places its cursor and traces. */
export function frameX(frame: number, nFrames: number, width: number): number {
  return (frame / Math.max(1, nFrames - 1)) * width;
}

/** The frame under x, the inverse of frameX (rounded, clamped). */
export function frameAtX(x: number, nFrames: number, width: number): number {
  const f = Math.round((x / Math.max(1, width)) * (nFrames - 1));
  return Math.min(nFrames - 1, Math.max(0, f));
}

/**
 * Tiles across a `width` × `height` strip: as many whole thumbnails as fit at that height
 * (aspect kept), each showing the thumbnail whose frame is nearest the frame at the tile's
 * centre, so a tile's picture is what the cursor shows at its middle.
 */
export function thumbTiles(
  strip: Omit<ThumbStrip, "url">,
  nFrames: number,
  width: number,
  height: number,
  view: { start: number; end: number } = { start: 0, end: nFrames - 1 },
): Tile[] {
  if (strip.count <= 0 || nFrames <= 0 || width <= 0 || height <= 0 || strip.width <= 0 || strip.height <= 0)
    return [];
  const natural = (strip.width * height) / strip.height;
  const span = Math.max(1, view.end - view.start);
  // No more tiles than thumbnails in the view (a tile would repeat its neighbour's picture).
  const inView = Math.max(1, Math.round((strip.count * Math.min(nFrames, span + 1)) / nFrames));
  const n = Math.max(1, Math.min(inView, Math.round(width / natural)));
  const w = width / n;
  const tiles: Tile[] = [];
  for (let i = 0; i < n; i++) {
    // The frame at the tile's centre, in the timeline's zoomed view (the whole drive unzoomed).
    const centre = Math.min(
      nFrames - 1,
      Math.max(0, Math.round(view.start + (((i + 0.5) * w) / width) * span)),
    );
    const k = Math.min(strip.count - 1, Math.max(0, Math.round(centre / Math.max(1, strip.every))));
    tiles.push({ k, frame: Math.min(nFrames - 1, k * strip.every), x: i * w, w });
  }
  return tiles;
}
