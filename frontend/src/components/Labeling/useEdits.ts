// Undo and clear on the labeling page. They go to the server (which keeps the history) once
// the buffer is sent; the timeline then shows the server's labels.

import { useState } from "preact/hooks";
import type { UserPublic } from "../../api/client";
import { errorMessage } from "../../api/errors";
import { labelEdits, labelingApi } from "../../lib/labeling/client";
import type { LabelingEngine } from "../../lib/labeling/engine";
import type { Session } from "./useLabelingSession";
import type { Takes } from "./useTakes";

/** Busy, and what the last edit did (or why it failed). */
export interface EditState {
  busy: boolean;
  text: string | null;
  bad: boolean;
}

export interface Edits {
  edit: EditState;
  /** Bumped when an edit replaced the corrections (the timeline redraws them). */
  version: number;
  undoTake: () => void;
  clearRange: () => void;
  undoEdit: () => void;
}

type EditCall = (s: Session) => Promise<{ changedFrames: number; start: number; end: number } | string>;

interface Options {
  session: Session | null;
  engine: { current: LabelingEngine | null };
  user: UserPublic;
  reviewOf: string | null;
  takes: Takes;
}

export function useEdits({ session, engine, user, reviewOf, takes }: Options): Edits {
  const [edit, setEdit] = useState<EditState>({ busy: false, text: null, bad: false });
  const [version, setVersion] = useState(0);

  const runEdit = async (what: string, call: EditCall) => {
    const s = session;
    if (!s || edit.busy || reviewOf) return;
    engine.current?.pause();
    setEdit({ busy: true, text: null, bad: false });
    try {
      await s.sender.flush();
      if (s.sender.current.buffered > 0)
        throw new Error("corrections are still being saved; try again once they are");
      const r = await call(s);
      if (typeof r === "string") {
        setEdit({ busy: false, text: r, bad: true }); // nothing to do, and why
        return;
      }
      s.correctionDeg.set(await labelingApi.corrections(s.drive.id, s.drive.nFrames, user.username));
      takes.forget();
      setVersion((v) => v + 1);
      setEdit({
        busy: false,
        text: `${what}: frames ${r.start}–${r.end} (${r.changedFrames} changed).`,
        bad: false,
      });
    } catch (e) {
      setEdit({
        busy: false,
        text: `${what} failed: ${errorMessage(e, "no answer from the server")}`,
        bad: true,
      });
    }
  };

  const undoTake = () => {
    const t = takes.lastTake();
    if (t) {
      void runEdit("Undid the last take", (s) => labelEdits.edit(s.drive.id, "revert", t.start, t.end));
      return;
    }
    // Nothing recorded on this page since it opened (a reload) or since the last edit: the
    // server's last take that still holds labels (after the buffer is sent: runEdit flushes).
    void runEdit("Undid the last take", async (s) => {
      const last = await labelEdits.lastTake(s.drive.id);
      if (!last) return "No take of yours on this drive is left to undo.";
      return labelEdits.edit(s.drive.id, "revert", last.start, last.end);
    });
  };
  const clearRange = () => {
    const r = engine.current?.range;
    if (!r) {
      setEdit({ busy: false, text: "Select a range first (shift-drag on the timeline).", bad: true });
      return;
    }
    void runEdit("Cleared", (s) => labelEdits.edit(s.drive.id, "clear", r.start, r.end));
  };
  const undoEdit = () => void runEdit("Undid the last undo or clear", (s) => labelEdits.undo(s.drive.id));

  return { edit, version, undoTake, clearRange, undoEdit };
}
