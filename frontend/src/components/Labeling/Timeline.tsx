import { useEffect, useRef, useState } from "preact/hooks";
import type { Range } from "../../lib/labeling/engine";
import type { ThumbStrip } from "../../lib/labeling/thumbnails";
import { markersInView, type Span } from "./interventions";
import { COLORS, drawThumbs, drawTraces } from "./timelineDraw";
import { Readout } from "./TimelineReadout";
import { follow, frameAt as frameInView, pan, type View, whole, xOf, zoomAt } from "./timelineView";

export interface TimelineHandle {
  setFrame(frame: number): void;
  /** Zoom in (factor < 1) or out around the playhead. */
  zoom(factor: number): void;
  /** Show the whole drive. */
  reset(): void;
}

export interface TimelineProps {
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
  /** For the hover readout in degrees: θ's full scale and the correction's device range. */
  thetaMaxDeg: number;
  rangeDeg: number;
  /** Frames where the person took over from the car's pilot: a marker strip above the traces. */
  interventions?: Span[];
}

/**
 * θ, correction and feedback over the drive; click to seek, shift-drag to select a range;
 * wheel (or a trackpad pinch) zooms around the pointer, shift-wheel pans, and the hover
 * readout gives the frame's θ, correction and feedback.
 */
export function Timeline(props: TimelineProps) {
  const { nFrames, fps, theta, correction, feedback, version, range, handle, onSeek, onSelect, thumbnails } =
    props;
  const [view, setView] = useState<View>(() => whole(nFrames));
  const viewRef = useRef(view);
  viewRef.current = view;
  const playhead = useRef(0);
  const [hover, setHover] = useState<number | null>(null);
  const wrap = useRef<HTMLDivElement>(null);
  const canvas = useRef<HTMLCanvasElement>(null);
  const strip = useRef<HTMLCanvasElement>(null);
  const cursor = useRef<HTMLDivElement>(null);
  const slider = useRef<HTMLDivElement>(null);
  const drag = useRef<{ mode: "seek" | "select"; from: number } | null>(null);
  /** Touches on the track; two of them pinch-zoom (from the view and spread they started with). */
  const touches = useRef(new Map<number, number>());
  const pinch = useRef<{ view: View; spread: number; anchor: number } | null>(null);
  const spread = () => {
    const xs = [...touches.current.values()];
    return Math.abs((xs[0] ?? 0) - (xs[1] ?? 0));
  };

  useEffect(() => {
    let lastText = "";
    handle({
      setFrame(frame) {
        const stepped = frame !== playhead.current;
        playhead.current = frame;
        const v = viewRef.current;
        // Zoomed in, the view follows a moving playhead (not a paused one: the user may be looking elsewhere).
        const moved = stepped ? follow(v, nFrames, frame) : v;
        if (moved !== v) {
          viewRef.current = moved;
          setView(moved);
        }
        if (cursor.current) cursor.current.style.left = `${xOf(viewRef.current, frame, 1) * 100}%`;
        const text = String(frame);
        if (slider.current && text !== lastText) {
          slider.current.setAttribute("aria-valuenow", text);
          slider.current.setAttribute(
            "aria-valuetext",
            `frame ${frame} of ${nFrames}, ${(frame / fps).toFixed(1)} s`,
          );
          lastText = text;
        }
      },
      zoom(factor) {
        setView((v) => zoomAt(v, nFrames, factor, playhead.current));
      },
      reset() {
        setView(whole(nFrames));
      },
    });
    return () => handle(null);
  }, [handle, nFrames, fps]);

  // The cursor follows a zoom at once (setFrame only runs while the engine ticks).
  useEffect(() => {
    if (cursor.current) cursor.current.style.left = `${xOf(view, playhead.current, 1) * 100}%`;
  }, [view]);

  // Wheel zoom / pan: a non-passive listener, so the page does not scroll meanwhile.
  useEffect(() => {
    const w = wrap.current;
    if (!w) return;
    const onWheel = (e: WheelEvent) => {
      e.preventDefault();
      const rect = w.getBoundingClientRect();
      const v = viewRef.current;
      const horizontal = e.shiftKey || Math.abs(e.deltaX) > Math.abs(e.deltaY);
      if (horizontal) {
        const d = e.shiftKey ? e.deltaY || e.deltaX : e.deltaX;
        setView(pan(v, nFrames, (d / Math.max(1, rect.width)) * (v.end - v.start)));
      } else {
        const anchor = frameInView(v, e.clientX - rect.left, rect.width);
        setView(zoomAt(v, nFrames, Math.exp(e.deltaY * (e.ctrlKey ? 0.01 : 0.002)), anchor));
      }
    };
    w.addEventListener("wheel", onWheel, { passive: false });
    return () => w.removeEventListener("wheel", onWheel);
  }, [nFrames]);

  useEffect(() => {
    const c = canvas.current;
    const w = wrap.current;
    if (!c || !w) return;
    const draw = () => drawTraces(c, w.clientWidth || 800, { theta, correction, feedback, range, view });
    draw();
    const ro = new ResizeObserver(draw);
    ro.observe(w);
    return () => ro.disconnect();
  }, [theta, correction, feedback, version, range, nFrames, view]);

  // The thumbnail strip: tiles placed by frame (thumbnails.ts), redrawn on resize.
  useEffect(() => {
    const c = strip.current;
    const w = wrap.current;
    if (!c || !w || !thumbnails) return;
    let img: HTMLImageElement | null = null;
    const draw = () => drawThumbs(c, w.clientWidth || 800, img, thumbnails, nFrames, viewRef.current);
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
  }, [thumbnails, nFrames, view]);

  const frameAt = (e: PointerEvent) => {
    const rect = (wrap.current as HTMLDivElement).getBoundingClientRect();
    return frameInView(view, e.clientX - rect.left, rect.width);
  };
  const zoomed = view.start > 0 || view.end < nFrames - 1;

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
          if (e.pointerType === "touch") touches.current.set(e.pointerId, e.clientX);
          if (touches.current.size === 2) {
            // A second finger: a pinch, not a seek.
            drag.current = null;
            const rect = (wrap.current as HTMLDivElement).getBoundingClientRect();
            const mid = [...touches.current.values()].reduce((a, b) => a + b, 0) / 2 - rect.left;
            pinch.current = {
              view,
              spread: Math.max(1, spread()),
              anchor: frameInView(view, mid, rect.width),
            };
            return;
          }
          drag.current = { mode: e.shiftKey ? "select" : "seek", from: f };
          if (!e.shiftKey) onSeek(f);
        }}
        onPointerMove={(e) => {
          if (touches.current.has(e.pointerId)) touches.current.set(e.pointerId, e.clientX);
          const p = pinch.current;
          if (p && touches.current.size === 2) {
            setView(zoomAt(p.view, nFrames, p.spread / Math.max(1, spread()), p.anchor));
            return;
          }
          const d = drag.current;
          const f = frameAt(e);
          setHover(f);
          if (!d) return;
          if (d.mode === "seek") onSeek(f);
          else onSelect({ start: Math.min(d.from, f), end: Math.max(d.from, f) });
        }}
        onPointerUp={(e) => {
          drag.current = null;
          touches.current.delete(e.pointerId);
          if (touches.current.size < 2) pinch.current = null;
        }}
        onPointerCancel={(e) => {
          touches.current.delete(e.pointerId);
          pinch.current = null;
        }}
        onPointerLeave={() => setHover(null)}
      >
        <div ref={wrap} class="timeline__canvas">
          {props.interventions && props.interventions.length > 0 && (
            <div
              class="timeline__interventions"
              role="img"
              aria-label={`Interventions: ${props.interventions.length} takeovers from the pilot`}
            >
              {markersInView(props.interventions, view).map((m) => (
                <span
                  key={m.left}
                  class="timeline__intervention"
                  style={{ left: `${m.left * 100}%`, width: `${m.width * 100}%` }}
                />
              ))}
            </div>
          )}
          <canvas ref={canvas} aria-hidden="true" />
          {thumbnails && (
            <canvas ref={strip} class="timeline__thumbs" role="img" aria-label="Thumbnail strip" />
          )}
          <div ref={cursor} class="timeline__cursor" />
        </div>
      </div>
      <div class="timeline__bar">
        <span class="timeline__zoom" role="group" aria-label="Zoom">
          <button
            type="button"
            class="button button--small button--quiet"
            aria-keyshortcuts="+"
            onClick={() => setView(zoomAt(view, nFrames, 0.5, playhead.current))}
          >
            Zoom in
          </button>
          <button
            type="button"
            class="button button--small button--quiet"
            aria-keyshortcuts="-"
            onClick={() => setView(zoomAt(view, nFrames, 2, playhead.current))}
          >
            Zoom out
          </button>
          <button
            type="button"
            class="button button--small button--quiet"
            aria-keyshortcuts="0"
            disabled={!zoomed}
            onClick={() => setView(whole(nFrames))}
          >
            Whole drive
          </button>
          <span class="muted" aria-label="Showing">
            {zoomed ? `frames ${view.start}–${view.end}` : "whole drive"}
          </span>
        </span>
        <Readout frame={hover} {...props} />
      </div>
      <ul class="timeline__legend" aria-label="Traces">
        <li style={{ color: COLORS.theta }}>θ (recorded steering)</li>
        <li style={{ color: COLORS.correction }}>correction</li>
        <li style={{ color: COLORS.feedback }}>feedback</li>
        {props.interventions && props.interventions.length > 0 && (
          <li class="timeline__legend-intervention">person took over from the pilot</li>
        )}
        {range && (
          <li>
            selected: frames {range.start}–{range.end}
          </li>
        )}
      </ul>
    </div>
  );
}
