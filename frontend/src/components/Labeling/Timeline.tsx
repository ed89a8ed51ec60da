import { useEffect, useRef } from "preact/hooks";
import type { Range } from "../../lib/labeling/engine";
import { type ThumbStrip, thumbTiles } from "./thumbnails";

export interface TimelineHandle {
  setFrame(frame: number): void;
}

interface Props {
  nFrames: number;
  fps: number;
  /** θ per frame in [-1, 1]. */
  theta: ArrayLike<number>;
  /** Correction per frame in [-1, 1] of the device range, NaN where unlabeled. */
  correction: Float32Array;
  /** Feedback per frame in [-1, 1], NaN where not computed. */
  feedback: Float32Array;
  /** Bumped when `correction` or `feedback` changed in place. */
  version: number;
  range: Range | null;
  handle: (h: TimelineHandle | null) => void;
  onSeek: (frame: number) => void;
  onSelect: (range: Range | null) => void;
  /** The drive's thumbnail strip, drawn under the traces (none for a telemetry-only drive). */
  thumbnails?: ThumbStrip | null;
}

const HEIGHT = 120;
const THUMB_HEIGHT = 40;
const COLORS = { theta: "#1d5fd1", correction: "#d1461d", feedback: "#1f7a3d", range: "rgba(229,161,0,0.18)" };

function drawTrace(
  ctx: CanvasRenderingContext2D,
  values: ArrayLike<number>,
  width: number,
  color: string,
  dashed = false,
): void {
  const n = values.length;
  if (n === 0) return;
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
      const v = values[i] as number;
      if (!Number.isNaN(v)) {
        sum += v;
        k++;
      }
    }
    if (k === 0) {
      pen = false;
      continue;
    }
    const x = ((col + 0.5) / cols) * width;
    const y = HEIGHT / 2 - (sum / k) * (HEIGHT / 2 - 6);
    if (pen) ctx.lineTo(x, y);
    else ctx.moveTo(x, y);
    pen = true;
  }
  ctx.stroke();
  ctx.setLineDash([]);
}

/** θ, correction and feedback over the whole drive; click to seek, shift-drag to select a range. */
export function Timeline({ nFrames, fps, theta, correction, feedback, version, range, handle, onSeek, onSelect, thumbnails }: Props) {
  const wrap = useRef<HTMLDivElement>(null);
  const canvas = useRef<HTMLCanvasElement>(null);
  const strip = useRef<HTMLCanvasElement>(null);
  const cursor = useRef<HTMLDivElement>(null);
  const slider = useRef<HTMLDivElement>(null);
  const drag = useRef<{ mode: "seek" | "select"; from: number } | null>(null);

  useEffect(() => {
    let lastText = "";
    handle({
      setFrame(frame) {
        if (cursor.current) cursor.current.style.left = `${(frame / Math.max(1, nFrames - 1)) * 100}%`;
        const text = String(frame);
        if (slider.current && text !== lastText) {
          slider.current.setAttribute("aria-valuenow", text);
          slider.current.setAttribute("aria-valuetext", `frame ${frame} of ${nFrames}, ${(frame / fps).toFixed(1)} s`);
          lastText = text;
        }
      },
    });
    return () => handle(null);
  }, [handle, nFrames, fps]);

  useEffect(() => {
    const c = canvas.current;
    const w = wrap.current;
    if (!c || !w) return;
    const draw = () => {
      const width = w.clientWidth || 800;
      const dpr = window.devicePixelRatio || 1;
      c.width = Math.round(width * dpr);
      c.height = Math.round(HEIGHT * dpr);
      c.style.height = `${HEIGHT}px`;
      const ctx = c.getContext("2d");
      if (!ctx) return;
      ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
      ctx.clearRect(0, 0, width, HEIGHT);
      if (range) {
        const x0 = (range.start / Math.max(1, nFrames - 1)) * width;
        const x1 = (range.end / Math.max(1, nFrames - 1)) * width;
        ctx.fillStyle = COLORS.range;
        ctx.fillRect(x0, 0, Math.max(2, x1 - x0), HEIGHT);
      }
      ctx.strokeStyle = "#d8dde4";
      ctx.lineWidth = 1;
      ctx.beginPath();
      ctx.moveTo(0, HEIGHT / 2);
      ctx.lineTo(width, HEIGHT / 2);
      ctx.stroke();
      drawTrace(ctx, theta, width, COLORS.theta);
      drawTrace(ctx, feedback, width, COLORS.feedback, true);
      drawTrace(ctx, correction, width, COLORS.correction);
    };
    draw();
    const ro = new ResizeObserver(draw);
    ro.observe(w);
    return () => ro.disconnect();
  }, [theta, correction, feedback, version, range, nFrames]);

  // The thumbnail strip: tiles placed by frame (thumbnails.ts), redrawn on resize.
  useEffect(() => {
    const c = strip.current;
    const w = wrap.current;
    if (!c || !w || !thumbnails) return;
    let img: HTMLImageElement | null = null;
    const draw = () => {
      const width = w.clientWidth || 800;
      const dpr = window.devicePixelRatio || 1;
      c.width = Math.round(width * dpr);
      c.height = Math.round(THUMB_HEIGHT * dpr);
      c.style.height = `${THUMB_HEIGHT}px`;
      const ctx = c.getContext("2d");
      if (!ctx || !img) return;
      ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
      ctx.clearRect(0, 0, width, THUMB_HEIGHT);
      for (const t of thumbTiles(thumbnails, nFrames, width, THUMB_HEIGHT)) {
        ctx.drawImage(img, t.k * thumbnails.width, 0, thumbnails.width, thumbnails.height, t.x, 0, t.w + 0.5, THUMB_HEIGHT);
      }
    };
    const image = new Image();
    image.decoding = "async";
    image.onload = () => {
      img = image;
      c.dataset.loaded = "true";
      draw();
    };
    image.src = thumbnails.url;
    const ro = new ResizeObserver(draw);
    ro.observe(w);
    return () => {
      ro.disconnect();
      image.onload = null;
    };
  }, [thumbnails, nFrames]);

  const frameAt = (e: PointerEvent) => {
    const rect = (wrap.current as HTMLDivElement).getBoundingClientRect();
    const x = Math.min(1, Math.max(0, (e.clientX - rect.left) / Math.max(1, rect.width)));
    return Math.round(x * (nFrames - 1));
  };

  return (
    <div class="timeline">
      <div
        ref={slider}
        class="timeline__track"
        role="slider"
        tabIndex={-1}
        aria-label="Timeline"
        aria-valuemin={0}
        aria-valuemax={nFrames - 1}
        aria-valuenow={0}
        onPointerDown={(e) => {
          const f = frameAt(e);
          (e.currentTarget as HTMLElement).setPointerCapture(e.pointerId);
          drag.current = { mode: e.shiftKey ? "select" : "seek", from: f };
          if (!e.shiftKey) onSeek(f);
        }}
        onPointerMove={(e) => {
          const d = drag.current;
          if (!d) return;
          const f = frameAt(e);
          if (d.mode === "seek") onSeek(f);
          else onSelect({ start: Math.min(d.from, f), end: Math.max(d.from, f) });
        }}
        onPointerUp={() => (drag.current = null)}
      >
        <div ref={wrap} class="timeline__canvas">
          <canvas ref={canvas} aria-hidden="true" />
          {thumbnails && <canvas ref={strip} class="timeline__thumbs" role="img" aria-label="Thumbnail strip" />}
          <div ref={cursor} class="timeline__cursor" />
        </div>
      </div>
      <ul class="timeline__legend" aria-label="Traces">
        <li style={{ color: COLORS.theta }}>θ (recorded steering)</li>
        <li style={{ color: COLORS.correction }}>correction</li>
        <li style={{ color: COLORS.feedback }}>feedback</li>
        {range && <li>selected: frames {range.start}–{range.end}</li>}
      </ul>
    </div>
  );
}
