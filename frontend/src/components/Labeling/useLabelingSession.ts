// The labeling page's session: the drive, the annotator's settings and labels, the
// IndexedDB buffer and the sender posting it (the pass it labels in), and the server's
// feedback once everything is saved. No playback here (usePlayer.ts).

import { useEffect, useRef, useState } from "preact/hooks";
import type { UserPublic } from "../../api/client";
import { errorMessage } from "../../api/errors";
import type { DriveInfo } from "../../lib/labeling/api";
import { labelingApi } from "../../lib/labeling/client";
import { setInputSettings } from "../../lib/labeling/input";
import { DEFAULT_SETTINGS, type InputSettings, normalizeSettings } from "../../lib/labeling/mapping";
import { SampleSender, type SenderStatus } from "../../lib/labeling/sender";
import { IdbSampleStore, type Scope } from "../../lib/labeling/store";

export interface Session {
  drive: DriveInfo;
  scope: Scope;
  rangeDeg: number;
  store: IdbSampleStore;
  sender: SampleSender;
  /** Corrections in degrees per frame (server's, then this page's), NaN = unlabeled. */
  correctionDeg: Float32Array;
  feedback: Float32Array;
}

interface Options {
  driveId: number;
  user: UserPublic;
  /** Review mode: this annotator's labels, no pass opened. */
  reviewOf: string | null;
  /** Called when the browser comes back online (beside the sender's retry). */
  onOnline: () => void;
}

export function useLabelingSession({ driveId, user, reviewOf, onOnline }: Options) {
  const [session, setSession] = useState<Session | null>(null);
  const [error, setError] = useState<string | null>(null);
  const [settings, setSettings] = useState<InputSettings>(DEFAULT_SETTINGS);
  // The sender's state only ("saved" fetches the feedback below): the save badge reads the
  // full status from the sender itself, so the page does not re-render for each sample added.
  // Not "saved" before the sender has looked in the buffer (see saveText).
  const [saveState, setSaveState] = useState<SenderStatus["state"]>("saving");
  /** Bumped when the server's feedback was written into session.feedback (the timeline redraws it). */
  const [feedbackVersion, setFeedbackVersion] = useState(0);
  const online = useRef(onOnline);
  online.current = onOnline;

  // Load the drive, the annotator's settings and labels, open the buffer and start sending.
  useEffect(() => {
    let cancelled = false;
    let started: Session | null = null;
    const onOnline = () => {
      started?.sender.nudge();
      online.current();
    };
    (async () => {
      try {
        const [drive, saved] = await Promise.all([labelingApi.drive(driveId), labelingApi.loadSettings()]);
        const s = normalizeSettings(saved);
        setInputSettings(s);
        setSettings(s);
        const store = await IdbSampleStore.open(user.id);
        // Continue this browser's open pass (its seq numbers are ours), else start a new one.
        // Reviewing opens none: the page only shows the annotator's labels.
        const pass = reviewOf
          ? { passId: -1, nextSeq: 0, rangeDeg: s.rangeDeg }
          : await labelingApi.openPassFor(
              driveId,
              s,
              async (passId) => (await store.nextSeq({ driveId, passId })) > 0,
            );
        const scope = { driveId, passId: pass.passId };
        if (!reviewOf) await store.raiseSeq(scope, pass.nextSeq);
        const [correctionDeg, feedback] = await Promise.all([
          labelingApi.corrections(driveId, drive.nFrames, reviewOf ?? user.username),
          labelingApi.feedback(driveId, drive.nFrames),
        ]);
        const sender = new SampleSender({
          store,
          post: (b, signal) => labelingApi.postBatch(b, signal),
          onStatus: (st) => setSaveState(st.state),
        });
        if (cancelled) {
          store.close();
          return;
        }
        started = { drive, scope, rangeDeg: pass.rangeDeg, store, sender, correctionDeg, feedback };
        sender.start();
        window.addEventListener("online", onOnline);
        setSession(started);
      } catch (e) {
        if (!cancelled) setError(errorMessage(e, `Could not open drive ${driveId}.`));
      }
    })();
    return () => {
      cancelled = true;
      window.removeEventListener("online", onOnline);
      if (started) {
        const s = started;
        // A last send on the way out; what does not make it stays in IndexedDB for next time.
        void s.sender.flush().finally(() => {
          s.sender.stop();
          s.store.close();
        });
      }
    };
  }, [driveId, user.id, user.username, reviewOf]);

  // Once everything is saved, the server's feedback for the new labels (the timeline's feedback trace).
  useEffect(() => {
    const s = session;
    if (!s || saveState !== "saved") return;
    let stale = false;
    const id = setTimeout(() => {
      labelingApi.feedback(s.drive.id, s.drive.nFrames).then(
        (f) => {
          if (stale) return;
          s.feedback.set(f);
          setFeedbackVersion((v) => v + 1);
        },
        () => {},
      );
    }, 300);
    return () => {
      stale = true;
      clearTimeout(id);
    };
  }, [session, saveState]);

  return { session, error, setError, settings, setSettings, feedbackVersion };
}
