// The timeline's canvases: the traces (θ, correction, feedback, the selected range) and the
// thumbnail strip, drawn for the frames in view at the canvas' CSS width.

import type { Range } from "../../lib/labeling/engine";
import { type ThumbStrip, thumbTiles } from "../../lib/labeling/thumbnails";
import { type View, xOf } from "./timelineView";

export const HEIGHT = 120;
export const THUMB_HEIGHT = 40;
export const COLORS = {
  theta: "#1d5fd1",
  correction: "#d1461d",
  feedback: "#1f7a3d",
  range: "rgba(229,161,0,0.18)",
};

function drawTrace(
  ctx: CanvasRenderingContext2D,
  values: ArrayLike<number>,
  view: View,
  width: number,
  color: string,
  dashed = false,
): void {
  const n = Math.min(values.length, view.end + 1) - view.start; // the frames in view
  if (n <= 0) return;
  ctx.strokeStyle = color;
  ctx.lineWidth = 1.5;
  ctx.setLineDash(dashed ? [4, 3] : []);
  ctx.beginPath();
  let pen = false;
  // One point per pixel column (the mean of its frames) keeps long drives cheap to draw.
  const cols = Math.min(n, Math.max(1, Math.floor(width)));
  for (let col = 0; col < cols; col++) {
    const a = Math.floor((col * n) / cols);
    const b = Math.max(a + 1, Math.floor(((col + 1) * n) / cols));
    let sum = 0;
    let k = 0;
    for (let i = a; i < b; i++) {
      const v = values[view.start + i] as number;
      if (!Number.isNaN(v)) {
        sum += v;
        k++;
      }
    }
    if (k === 0) {
      pen = false;
      continue;
    }
    const x = xOf(view, view.start + ((col + 0.5) / cols) * (n - 1), width);
    const y = HEIGHT / 2 - (sum / k) * (HEIGHT / 2 - 6);
    if (pen) ctx.lineTo(x, y);
    else ctx.moveTo(x, y);
    pen = true;
  }
  ctx.stroke();
  ctx.setLineDash([]);
}

/** Sizes `c` for `width` × `height` CSS px on this display; its context, scaled, or null. */
function fit(c: HTMLCanvasElement, width: number, height: number): CanvasRenderingContext2D | null {
  const dpr = window.devicePixelRatio || 1;
  c.width = Math.round(width * dpr);
  c.height = Math.round(height * dpr);
  c.style.height = `${height}px`;
  const ctx = c.getContext("2d");
  ctx?.setTransform(dpr, 0, 0, dpr, 0, 0);
  return ctx;
}

export interface Traces {
  theta: ArrayLike<number>;
  correction: Float32Array;
  feedback: Float32Array;
  range: Range | null;
  view: View;
}

/** The selected range, the zero line and the three traces. */
export function drawTraces(c: HTMLCanvasElement, width: number, t: Traces): void {
  const ctx = fit(c, width, HEIGHT);
  if (!ctx) return;
  const { range, view } = t;
  ctx.clearRect(0, 0, width, HEIGHT);
  if (range) {
    const x0 = xOf(view, range.start, width);
    const x1 = xOf(view, range.end, width);
    ctx.fillStyle = COLORS.range;
    ctx.fillRect(x0, 0, Math.max(2, x1 - x0), HEIGHT);
  }
  ctx.strokeStyle = "#d8dde4";
  ctx.lineWidth = 1;
  ctx.beginPath();
  ctx.moveTo(0, HEIGHT / 2);
  ctx.lineTo(width, HEIGHT / 2);
  ctx.stroke();
  drawTrace(ctx, t.theta, view, width, COLORS.theta);
  drawTrace(ctx, t.feedback, view, width, COLORS.feedback, true);
  drawTrace(ctx, t.correction, view, width, COLORS.correction);
}

/** The thumbnail strip: tiles placed by frame (thumbnails.ts); only sized until `img` loaded. */
export function drawThumbs(
  c: HTMLCanvasElement,
  width: number,
  img: HTMLImageElement | null,
  strip: ThumbStrip,
  nFrames: number,
  view: View,
): void {
  const ctx = fit(c, width, THUMB_HEIGHT);
  if (!ctx || !img) return;
  ctx.clearRect(0, 0, width, THUMB_HEIGHT);
  for (const t of thumbTiles(strip, nFrames, width, THUMB_HEIGHT, view)) {
    ctx.drawImage(img, t.k * strip.width, 0, strip.width, strip.height, t.x, 0, t.w + 0.5, THUMB_HEIGHT);
  }
}
