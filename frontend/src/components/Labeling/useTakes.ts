// The labeling page's takes: each sample the engine finalizes goes into the session's
// corrections (degrees) and the sender's buffer, tagged with its take's id, and the frames
// of the last take are kept for "Undo last take".

import { useCallback, useEffect, useRef } from "preact/hooks";
import { clamp } from "../../lib/labeling/mapping";
import type { Sample } from "../../lib/labeling/sampler";
import type { Session } from "./useLabelingSession";

export interface FrameSpan {
  start: number;
  end: number;
}

export interface Takes {
  /** The engine's onSamples. */
  onSamples: (samples: Sample[], takeNumber: number) => void;
  /** The frames of the last take recorded on this page, or null (none yet, or forgotten). */
  lastTake: () => FrameSpan | null;
  /** After an undo or a clear: "Undo last take" then asks the server instead. */
  forget: () => void;
}

export function useTakes(session: Session | null): Takes {
  /**
   * The last take (one press of play while recording): its number (the engine's), its id (its
   * start time in ms, sent with its batches) and its frames. Null after an undo or clear and
   * when the page opens: "Undo last take" then asks the server for the last take that still
   * holds labels (GET .../labels/takes), so it survives a reload.
   */
  const take = useRef<{ number: number; id: number; start: number; end: number } | null>(null);
  const lastTakeId = useRef(0);

  const onSamples = useCallback(
    (samples: Sample[], takeNumber: number) => {
      const s = session;
      if (!s || samples.length === 0) return;
      let t = take.current;
      if (t?.number !== takeNumber) {
        const id = Math.max(Date.now(), lastTakeId.current + 1);
        lastTakeId.current = id;
        t = { number: takeNumber, id, start: Number.POSITIVE_INFINITY, end: -1 };
      }
      const takeId = t.id;
      const inDeg = samples.map((x) => ({ ...x, c: clamp(x.c) * s.rangeDeg, take: takeId }));
      for (const x of inDeg) s.correctionDeg[x.frame] = x.c;
      for (const x of inDeg) {
        t.start = Math.min(t.start, x.frame);
        t.end = Math.max(t.end, x.frame);
      }
      take.current = t;
      s.sender.add(s.scope, inDeg); // counted at once, written to IndexedDB in grouped transactions
    },
    [session],
  );
  // Each session (drive) gets a new engine, whose takes count from 1 again.
  useEffect(() => {
    take.current = null;
  }, [session]);

  return {
    onSamples,
    lastTake: () => {
      const t = take.current;
      return t && t.end >= 0 ? { start: t.start, end: t.end } : null;
    },
    forget: () => {
      take.current = null;
    },
  };
}
