// The labeling page's player: the engine (lib/labeling/engine.ts) and its frame cache,
// created once the session and the canvas are there, and the engine's snapshot the page
// renders (useEngineSnapshot: renewed when it changes, at most 10 times a second while
// playing); the wheel and the timeline cursor are updated every animation frame through
// `onFrame`, outside component state.

import { useEffect, useRef, useState } from "preact/hooks";
import { errorMessage } from "../../api/errors";
import type { DriveInfo } from "../../lib/labeling/api";
import { labelingApi } from "../../lib/labeling/client";
import { type EngineView, LabelingEngine } from "../../lib/labeling/engine";
import { FrameCache } from "../../lib/labeling/frames";
import type { Sample } from "../../lib/labeling/sampler";
import { useEngineSnapshot } from "./useEngineSnapshot";
import type { Session } from "./useLabelingSession";

function drawNoImage(drive: DriveInfo) {
  return (ctx: CanvasRenderingContext2D, frame: number) => {
    const { canvas } = ctx;
    if (canvas.width !== 640) {
      canvas.width = 640;
      canvas.height = 360;
    }
    ctx.fillStyle = "#2b3440";
    ctx.fillRect(0, 0, 640, 360);
    ctx.fillStyle = "#cfd6df";
    ctx.font = "20px system-ui, sans-serif";
    ctx.fillText("Telemetry-only drive: no camera frames", 24, 40);
    ctx.fillText(`frame ${frame}  θ ${((drive.theta[frame] ?? 0) * drive.thetaMaxDeg).toFixed(1)}°`, 24, 72);
  };
}

interface Options {
  session: Session | null;
  canvas: { current: HTMLCanvasElement | null };
  onSamples: (samples: Sample[], take: number) => void;
  reviewOf: string | null;
  /** Every animation frame (wheel, timeline cursor). */
  onFrame: (v: EngineView, s: Session) => void;
  onError: (message: string) => void;
}

export function usePlayer({ session, canvas, onSamples, reviewOf, onFrame, onError }: Options) {
  /** The engine as state (the snapshot hook subscribes to it); `engine` for callbacks. */
  const [player, setPlayer] = useState<LabelingEngine | null>(null);
  const engine = useRef<LabelingEngine | null>(null);
  const frameCache = useRef<FrameCache | null>(null);
  const frameHook = useRef(onFrame);
  frameHook.current = onFrame;
  const errorHook = useRef(onError);
  errorHook.current = onError;

  // The player: created once the drive and the canvas are there.
  useEffect(() => {
    const s = session;
    const c = canvas.current;
    if (!s || !c) return;
    let frames: FrameCache | null = null;
    let disposed = false;
    const create = (cache: FrameCache | null) => {
      const e = new LabelingEngine({
        drive: {
          nFrames: s.drive.nFrames,
          times: s.drive.times,
          theta: s.drive.theta,
          thetaMaxDeg: s.drive.thetaMaxDeg,
          fps: s.drive.fps,
        },
        frames: cache,
        canvas: c,
        onSamples,
        drawPlaceholder: drawNoImage(s.drive),
        onFrame: (v) => frameHook.current(v, s),
      });
      engine.current = e;
      if (reviewOf) e.setRecording(false);
      e.start();
      e.seek(0);
      setPlayer(e);
    };
    if (s.drive.hasImages) {
      void labelingApi.chunkIndex(s.drive.id).then(
        (index) => {
          if (disposed) return;
          frames = new FrameCache({
            nFrames: s.drive.nFrames,
            chunkSize: index.chunkFrames,
            load: (chunk, signal) => labelingApi.chunk(s.drive.id, chunk, index, signal),
          });
          frameCache.current = frames;
          create(frames);
        },
        (e) => errorHook.current(errorMessage(e, "Could not load the frame index.")),
      );
    } else {
      create(null);
    }
    return () => {
      disposed = true;
      engine.current?.destroy();
      engine.current = null;
      frameCache.current = null;
      setPlayer(null);
    };
  }, [session, onSamples]);

  const snapshot = useEngineSnapshot(player);
  return { engine, frameCache, ready: player !== null, snapshot };
}
