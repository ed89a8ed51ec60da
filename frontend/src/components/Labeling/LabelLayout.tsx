import type { ComponentChildren, RefObject } from "preact";
import type { LabelingEngine } from "../../lib/labeling/engine";
import { droppedFrames } from "../../lib/labeling/engine";
import type { EngineSnapshot } from "../../lib/labeling/snapshot";
import type { ThumbStrip } from "../../lib/labeling/thumbnails";
import { quoted } from "../../lib/quote";
import { Link } from "../Link/Link";
import { CompleteBar } from "./CompleteBar";
import { Diagnostics, pct } from "./Diagnostics";
import { FramesBanner } from "./FramesBanner";
import { PlaybackControls } from "./PlaybackControls";
import { EditBar, RangeBar } from "./RangeBar";
import { SaveIndicator } from "./SaveIndicator";
import { SteeringWheel, type WheelHandle } from "./SteeringWheel";
import { Timeline, type TimelineHandle } from "./Timeline";
import { type Completion, labeledFrames } from "./useCompletion";
import type { Edits } from "./useEdits";
import type { Session } from "./useLabelingSession";

interface Props {
  session: Session;
  snap: EngineSnapshot;
  engine: LabelingEngine | null;
  ready: boolean;
  reviewOf: string | null;
  canvas: RefObject<HTMLCanvasElement>;
  wheel: (h: WheelHandle | null) => void;
  timeline: (h: TimelineHandle | null) => void;
  thumbs: ThumbStrip | null;
  /** Changes whenever the corrections or the feedback changed in place. */
  version: number;
  edits: Edits;
  completion: Completion;
  labelRange: () => void;
  openHelp: () => void;
  openInput: () => void;
  /** The dialogs. */
  children: ComponentChildren;
}

/** The labeling page as the annotator sees it; the state lives in LabelDrive's hooks. */
export function LabelLayout(props: Props) {
  const { session, snap: view, engine: eng, ready, reviewOf, edits, completion } = props;
  const { drive } = session;
  const correctionNorm = new Float32Array(session.correctionDeg.length);
  for (let i = 0; i < correctionNorm.length; i++)
    correctionNorm[i] = (session.correctionDeg[i] as number) / session.rangeDeg;
  const labeled = labeledFrames(session.correctionDeg);
  const takeDropped = droppedFrames(view.lastTake);
  const slower = view.speed > 0.5 ? 0.5 : 0.25;

  return (
    <section class="page label" aria-labelledby="page-title">
      <header class="label__header">
        <h1 id="page-title">{drive.name}</h1>
        {reviewOf ? (
          <p class="badge" aria-label="Reviewing">
            Reviewing {reviewOf}'s labels (read-only) ·{" "}
            <Link href={`/review?project=${drive.projectId}`}>Back to the review queue</Link>
          </p>
        ) : (
          <SaveIndicator sender={session.sender} />
        )}
      </header>
      <FramesBanner buffering={view.buffering} health={view.frames} frame={view.frame} />
      <div class="label__main">
        <div class="label__video">
          <canvas
            ref={props.canvas}
            class="label__canvas"
            role="img"
            aria-label={`Frame ${view.frame} of ${drive.nFrames}`}
            width={640}
            height={360}
          />
        </div>
        <aside class="label__side">
          <SteeringWheel handle={props.wheel} rangeDeg={session.rangeDeg} />
          <p class="muted">
            Input: {view.source === "none" ? "no input (connect a gamepad, or use ← →)" : view.source}
          </p>
          <div class="label__buttons">
            <button type="button" class="button button--quiet" onClick={props.openInput}>
              Input settings
            </button>
            <button type="button" class="button button--quiet" onClick={props.openHelp} aria-keyshortcuts="?">
              Help
            </button>
          </div>
        </aside>
      </div>

      <PlaybackControls
        engine={eng}
        view={view}
        ready={ready}
        nFrames={drive.nFrames}
        fps={drive.fps}
        reviewOf={reviewOf}
      />

      {takeDropped.warn && !reviewOf && (
        <p role="alert" aria-label="Dropped frames" class="review-note">
          Your display drops frames: play at {slower}×. {pct(takeDropped.share)} of the frames of the last
          take were never drawn and got corrections interpolated from their neighbours.{" "}
          <button type="button" class="button button--quiet" onClick={() => eng?.setSpeed(slower)}>
            Switch to {slower}×
          </button>
        </p>
      )}

      <Timeline
        nFrames={drive.nFrames}
        fps={drive.fps}
        theta={drive.theta}
        correction={correctionNorm}
        feedback={session.feedback}
        version={props.version}
        range={view.range}
        handle={props.timeline}
        onSeek={(f) => eng?.seek(f)}
        onSelect={(r) => eng?.setRange(r)}
        thumbnails={props.thumbs}
        thetaMaxDeg={drive.thetaMaxDeg}
        rangeDeg={session.rangeDeg}
        interventions={drive.interventions}
      />

      <RangeBar
        engine={eng}
        view={view}
        ready={ready}
        nFrames={drive.nFrames}
        labeled={labeled}
        reviewOf={reviewOf}
        labelRange={props.labelRange}
      />
      {!reviewOf && <EditBar edits={edits} range={view.range} ready={ready} />}

      {completion.review.status === "rejected" && (
        <p role="alert" aria-label="Review" class="review-note">
          A reviewer sent this drive back: {quoted(completion.review.comment)} Fix it, then mark it complete
          again.
        </p>
      )}
      {!reviewOf && (
        <CompleteBar completion={completion} ready={ready} labeled={labeled} nFrames={drive.nFrames} />
      )}

      <Diagnostics snap={view} />
      {props.children}
    </section>
  );
}
