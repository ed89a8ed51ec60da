import { useRef, useState } from "preact/hooks";
import type { UserPublic } from "../../api/client";
import { errorMessage } from "../../api/errors";
import { labelingApi } from "../../lib/labeling/client";
import type { FrameCache } from "../../lib/labeling/frames";
import { setInputSettings } from "../../lib/labeling/input";
import type { InputSettings } from "../../lib/labeling/mapping";
import { Link } from "../Link/Link";
import { HelpOverlay } from "./HelpOverlay";
import { InputSettingsDialog } from "./InputSettingsDialog";
import { LabelLayout } from "./LabelLayout";
import type { WheelHandle } from "./SteeringWheel";
import type { TimelineHandle } from "./Timeline";
import { useCompletion } from "./useCompletion";
import { useEdits } from "./useEdits";
import { useLabelingSession } from "./useLabelingSession";
import { usePlayer } from "./usePlayer";
import { usePlaybackKeys } from "./useShortcuts";
import { useTakes } from "./useTakes";
import { useThumbnails } from "./useThumbnails";
import "./labeling.css";

interface Props {
  driveId: number;
  user: UserPublic;
  /** Review mode: replay this annotator's labels, read-only (no pass opened, nothing recorded). */
  reviewOf?: string | null;
}

/**
 * Replays one drive and records the annotator's corrections frame by frame. The parts: the
 * session (useLabelingSession), the player (usePlayer), the takes (useTakes), undo and clear
 * (useEdits), completion (useCompletion); LabelLayout draws the page.
 */
export function LabelDrive({ driveId, user, reviewOf = null }: Props) {
  const [help, setHelp] = useState(false);
  const [inputOpen, setInputOpen] = useState(false);
  const canvas = useRef<HTMLCanvasElement>(null);
  const wheel = useRef<WheelHandle | null>(null);
  const timeline = useRef<TimelineHandle | null>(null);
  const cache = useRef<FrameCache | null>(null);

  const { session, error, setError, settings, setSettings, feedbackVersion } = useLabelingSession({
    driveId,
    user,
    reviewOf,
    onOnline: () => cache.current?.retryNow(),
  });
  const takes = useTakes(session);
  const { engine, frameCache, ready, snapshot } = usePlayer({
    session,
    canvas,
    onSamples: takes.onSamples,
    reviewOf,
    onError: setError,
    onFrame: (v, s) => {
      wheel.current?.update((s.drive.theta[v.frame] ?? 0) * s.drive.thetaMaxDeg, v.input.value * s.rangeDeg);
      timeline.current?.setFrame(v.frame);
    },
  });
  cache.current = frameCache.current;
  const thumbs = useThumbnails(session);
  const edits = useEdits({ session, engine, user, reviewOf, takes });
  const completion = useCompletion(session, engine);

  const labelRange = () => {
    const eng = engine.current;
    if (!eng || reviewOf) return;
    const r = eng.range ?? { start: 0, end: eng.clock.length - 1 };
    eng.setRecording(true);
    eng.seek(r.start);
    eng.play();
  };

  // The page's shortcuts beside the playback keys, read at each key press.
  usePlaybackKeys(
    engine,
    {
      "?": () => setHelp(true),
      r: labelRange,
      R: labelRange,
      "+": () => timeline.current?.zoom(0.5),
      "=": () => timeline.current?.zoom(0.5),
      "-": () => timeline.current?.zoom(2),
      "0": () => timeline.current?.reset(),
      u: edits.undoTake,
      U: edits.undoEdit,
      Delete: edits.clearRange,
    },
    help || inputOpen,
  );

  const saveSettings = async (next: InputSettings): Promise<string | null> => {
    try {
      await labelingApi.saveSettings(next);
      setSettings(next);
      setInputSettings(next);
      return null;
    } catch (e) {
      return errorMessage(e, "Could not save the settings.");
    }
  };

  if (error) {
    return (
      <section class="page" aria-labelledby="page-title">
        <h1 id="page-title">Label</h1>
        <p role="alert" class="error">
          {error}
        </p>
        <Link href="/label">Back to the queue</Link>
      </section>
    );
  }
  if (!session) {
    return (
      <p class="loading" role="status">
        Loading drive…
      </p>
    );
  }

  return (
    <LabelLayout
      session={session}
      snap={snapshot}
      engine={engine.current}
      ready={ready}
      reviewOf={reviewOf}
      canvas={canvas}
      wheel={(h) => (wheel.current = h)}
      timeline={(h) => (timeline.current = h)}
      thumbs={thumbs}
      // Each counter only grows, so their sum changes whenever the corrections or the feedback did.
      version={snapshot.samples.recorded + edits.version + feedbackVersion}
      edits={edits}
      completion={completion}
      labelRange={labelRange}
      openHelp={() => setHelp(true)}
      openInput={() => setInputOpen(true)}
    >
      <HelpOverlay open={help} onClose={() => setHelp(false)} />
      <InputSettingsDialog
        open={inputOpen}
        settings={settings}
        onClose={() => setInputOpen(false)}
        onSave={saveSettings}
      />
    </LabelLayout>
  );
}
