// "Mark labeling complete": whether this annotator has completed the drive, the reviewer's
// verdict on the last completed pass, and the next drive in the queue once it is done.

import { useEffect, useState } from "preact/hooks";
import { errorMessage } from "../../api/errors";
import type { QueueItem } from "../../lib/labeling/api";
import { completedAt, completePass, labelingApi } from "../../lib/labeling/client";
import type { LabelingEngine } from "../../lib/labeling/engine";
import type { Session } from "./useLabelingSession";

export interface DoneState {
  at: string | null;
  busy: boolean;
  error: string | null;
}

export interface Review {
  status: QueueItem["reviewStatus"];
  comment: string;
}

export interface Completion {
  done: DoneState;
  /** Asking "complete below 100 %?" before marking complete. */
  confirmLow: boolean;
  keepLabeling: () => void;
  /** The queue's next drive not completed yet, once this one is. */
  next: QueueItem | null;
  /** This drive's queue entry: the reviewer's verdict on the last completed pass. */
  review: Review;
  markComplete: (force?: boolean) => Promise<void>;
}

/** The frames labeled so far (NaN = unlabeled). */
export const labeledFrames = (correctionDeg: Float32Array): number =>
  correctionDeg.reduce((n, v) => (Number.isNaN(v) ? n : n + 1), 0);

export function useCompletion(
  session: Session | null,
  engine: { current: LabelingEngine | null },
): Completion {
  const [done, setDone] = useState<DoneState>({ at: null, busy: false, error: null });
  const [confirmLow, setConfirmLow] = useState(false);
  const [next, setNext] = useState<QueueItem | null>(null);
  const [review, setReview] = useState<Review>({ status: null, comment: "" });

  useEffect(() => {
    const s = session;
    if (!s) return;
    let stale = false;
    completedAt(s.drive.id).then(
      (at) => !stale && setDone((d) => ({ ...d, at })),
      () => {},
    );
    labelingApi.queue().then(
      (items) => {
        const mine = items.find((i) => i.driveId === s.drive.id);
        if (!stale && mine) setReview({ status: mine.reviewStatus, comment: mine.reviewComment });
      },
      () => {},
    );
    return () => {
      stale = true;
    };
  }, [session]);

  // Send what is buffered, then mark the pass complete (the drive counts as done in the queue).
  // Below 100 % coverage it asks first, saying how much is labeled.
  const markComplete = async (force = false) => {
    const s = session;
    if (!s || done.busy) return;
    engine.current?.pause();
    if (!force && labeledFrames(s.correctionDeg) < s.drive.nFrames) {
      setConfirmLow(true);
      return;
    }
    setConfirmLow(false);
    setDone((d) => ({ ...d, busy: true, error: null }));
    try {
      await s.sender.flush();
      if (s.sender.current.buffered > 0) {
        throw new Error(
          `${s.sender.current.buffered} corrections are not saved yet; try again once they are.`,
        );
      }
      const at = await completePass(s.scope.passId);
      setDone({ at, busy: false, error: null });
      setReview({ status: null, comment: "" });
      const queue = await labelingApi.queue().catch(() => [] as QueueItem[]);
      setNext(queue.find((i) => !i.completed && i.driveId !== s.drive.id) ?? null);
    } catch (e) {
      setDone((d) => ({ ...d, busy: false, error: errorMessage(e, "Could not mark the drive complete.") }));
    }
  };

  return { done, confirmLow, keepLabeling: () => setConfirmLow(false), next, review, markComplete };
}
