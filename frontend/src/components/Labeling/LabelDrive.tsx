import { useCallback, useEffect, useRef, useState } from "preact/hooks";
import type { UserPublic } from "../../api/client";
import { errorMessage } from "../../api/errors";
import { share } from "../../lib/charts";
import type { QueueItem } from "../../lib/labeling/api";
import {
  completedAt,
  completePass,
  labelEdits,
  labelingApi,
  thumbnailStrip,
} from "../../lib/labeling/client";
import { droppedFrames, type SampleCounts } from "../../lib/labeling/engine";
import type { FrameCache, FrameHealth } from "../../lib/labeling/frames";
import { setInputSettings } from "../../lib/labeling/input";
import { clamp, type InputSettings } from "../../lib/labeling/mapping";
import type { Sample } from "../../lib/labeling/sampler";
import type { ThumbStrip } from "../../lib/labeling/thumbnails";
import { quoted } from "../../lib/quote";
import { Link } from "../Link/Link";
import { FramesBanner } from "./FramesBanner";
import { HelpOverlay } from "./HelpOverlay";
import { InputSettingsDialog } from "./InputSettingsDialog";
import { PlaybackControls } from "./PlaybackControls";
import { SaveIndicator } from "./SaveIndicator";
import { SteeringWheel, type WheelHandle } from "./SteeringWheel";
import { Timeline, type TimelineHandle } from "./Timeline";
import { type Session, useLabelingSession } from "./useLabelingSession";
import { usePlayer } from "./usePlayer";
import { useShortcuts } from "./useShortcuts";
import "./labeling.css";

interface Props {
  driveId: number;
  user: UserPublic;
  /** Review mode: replay this annotator's labels, read-only (no pass opened, nothing recorded). */
  reviewOf?: string | null;
}

/** Replays one drive and records the annotator's corrections frame by frame. */
export function LabelDrive({ driveId, user, reviewOf = null }: Props) {
  const [version, setVersion] = useState(0);
  const [help, setHelp] = useState(false);
  const [inputOpen, setInputOpen] = useState(false);
  const [stats, setStats] = useState({
    late: 0,
    stalls: 0,
    stalledMs: 0,
    seekMs: null as number | null,
    maxSeekMs: 0,
    samples: { recorded: 0, interpolated: 0 } as SampleCounts,
    lastTake: { recorded: 0, interpolated: 0 } as SampleCounts,
  });
  const [frameHealth, setFrameHealth] = useState<FrameHealth>({ failures: 0, reason: null, retryAt: null });
  const [now, setNow] = useState(Date.now());
  const [thumbs, setThumbs] = useState<ThumbStrip | null>(null);
  const [done, setDone] = useState<{ at: string | null; busy: boolean; error: string | null }>({
    at: null,
    busy: false,
    error: null,
  });
  /** Asking "complete below 100 %?" before marking complete. */
  const [confirmLow, setConfirmLow] = useState(false);
  const [next, setNext] = useState<QueueItem | null>(null);
  /** This drive's queue entry: the reviewer's verdict on the last completed pass. */
  const [review, setReview] = useState<{ status: QueueItem["reviewStatus"]; comment: string }>({
    status: null,
    comment: "",
  });
  /** Undo / clear: busy, and what the last one did (or why it failed). */
  const [edit, setEdit] = useState<{ busy: boolean; text: string | null; bad: boolean }>({
    busy: false,
    text: null,
    bad: false,
  });
  /**
   * The frames recorded in the last take (one press of play while recording), its number
   * (the engine's) and its id (its start time in ms, sent with its batches). Null after an
   * undo or clear and when the page opens: "Undo last take" then asks the server for the
   * last take that still holds labels (GET .../labels/takes), so it survives a reload.
   */
  const take = useRef<{ number: number; id: number; start: number; end: number } | null>(null);
  const lastTakeId = useRef(0);

  const canvas = useRef<HTMLCanvasElement>(null);
  const wheel = useRef<WheelHandle | null>(null);
  const timeline = useRef<TimelineHandle | null>(null);
  const cache = useRef<FrameCache | null>(null);

  const { session, error, setError, settings, setSettings, status } = useLabelingSession({
    driveId,
    user,
    reviewOf,
    onOnline: () => cache.current?.retryNow(),
  });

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

  const { engine, frameCache, ready, view } = usePlayer({
    session,
    canvas,
    onSamples,
    reviewOf,
    onError: setError,
    onFrame: (v, s) => {
      wheel.current?.update((s.drive.theta[v.frame] ?? 0) * s.drive.thetaMaxDeg, v.input.value * s.rangeDeg);
      timeline.current?.setFrame(v.frame);
    },
  });
  cache.current = frameCache.current;

  // The timeline's thumbnail strip and whether this annotator has completed the drive.
  useEffect(() => {
    const s = session;
    if (!s) return;
    let stale = false;
    if (s.drive.hasImages) {
      thumbnailStrip(s.drive.id).then(
        (t) => !stale && setThumbs(t),
        () => {},
      );
    }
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
    const labeledNow = s.correctionDeg.reduce((n, v) => (Number.isNaN(v) ? n : n + 1), 0);
    if (!force && labeledNow < s.drive.nFrames) {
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

  // Timeline traces and diagnostics, a few times a second.
  useEffect(() => {
    const id = setInterval(() => {
      setVersion((v) => v + 1);
      setNow(Date.now());
      const st = engine.current?.stats;
      if (st)
        setStats({
          late: st.lateFrames,
          stalls: st.stalls,
          stalledMs: st.stalledMs,
          seekMs: st.lastSeekMs,
          maxSeekMs: st.maxSeekMs,
          samples: { ...st.samples },
          lastTake: { ...st.lastTake },
        });
      const h = frameCache.current?.health;
      if (h)
        setFrameHealth((old) =>
          old.failures === h.failures && old.reason === h.reason && old.retryAt === h.retryAt ? old : h,
        );
    }, 500);
    return () => clearInterval(id);
  }, []);

  // Undo and clear go to the server (which keeps the history); the timeline then shows its labels.
  const runEdit = async (
    what: string,
    call: (s: Session) => Promise<{ changedFrames: number; start: number; end: number } | string>,
  ) => {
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
      take.current = null;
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
    const t = take.current;
    if (t && t.end >= 0) {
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

  // The page's shortcuts beside the playback keys (useShortcuts.ts), read at each key press.
  const keys = useRef<Record<string, () => void>>({});
  keys.current = {
    help: () => setHelp(true),
    r: () => labelRange(),
    R: () => labelRange(),
    "+": () => timeline.current?.zoom(0.5),
    "=": () => timeline.current?.zoom(0.5),
    "-": () => timeline.current?.zoom(2),
    "0": () => timeline.current?.reset(),
    u: undoTake,
    U: undoEdit,
    Delete: clearRange,
  };
  useShortcuts(engine, keys, help || inputOpen);

  const labelRange = () => {
    const eng = engine.current;
    if (!eng || reviewOf) return;
    const r = eng.range ?? { start: 0, end: eng.clock.length - 1 };
    eng.setRecording(true);
    eng.seek(r.start);
    eng.play();
  };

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

  const { drive } = session;
  const eng = engine.current;
  const correctionNorm = new Float32Array(session.correctionDeg.length);
  for (let i = 0; i < correctionNorm.length; i++)
    correctionNorm[i] = (session.correctionDeg[i] as number) / session.rangeDeg;
  const labeled = session.correctionDeg.reduce((n, v) => (Number.isNaN(v) ? n : n + 1), 0);
  const pct = (x: number) => `${Math.round(x * 100)} %`;
  const sessionDropped = droppedFrames(stats.samples);
  const takeDropped = droppedFrames(stats.lastTake);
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
          <SaveIndicator status={status} now={now} />
        )}
      </header>
      <FramesBanner buffering={view.buffering} health={frameHealth} frame={view.frame} />
      <div class="label__main">
        <div class="label__video">
          <canvas
            ref={canvas}
            class="label__canvas"
            role="img"
            aria-label={`Frame ${view.frame} of ${drive.nFrames}`}
            width={640}
            height={360}
          />
        </div>
        <aside class="label__side">
          <SteeringWheel handle={(h) => (wheel.current = h)} rangeDeg={session.rangeDeg} />
          <p class="muted">
            Input: {view.source === "none" ? "no input (connect a gamepad, or use ← →)" : view.source}
          </p>
          <div class="label__buttons">
            <button type="button" class="button button--quiet" onClick={() => setInputOpen(true)}>
              Input settings
            </button>
            <button
              type="button"
              class="button button--quiet"
              onClick={() => setHelp(true)}
              aria-keyshortcuts="?"
            >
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
        version={version}
        range={view.range}
        handle={(h) => (timeline.current = h)}
        onSeek={(f) => eng?.seek(f)}
        onSelect={(r) => eng?.setRange(r)}
        thumbnails={thumbs}
        thetaMaxDeg={drive.thetaMaxDeg}
        rangeDeg={session.rangeDeg}
        interventions={drive.interventions}
      />

      <fieldset class="range" aria-label="Range" disabled={!ready}>
        <button
          type="button"
          class="button button--quiet"
          onClick={() =>
            eng?.setRange({ start: eng.frame, end: Math.max(eng.frame, eng.range?.end ?? drive.nFrames - 1) })
          }
        >
          Range start here
        </button>
        <button
          type="button"
          class="button button--quiet"
          onClick={() => eng?.setRange({ start: Math.min(eng.frame, eng.range?.start ?? 0), end: eng.frame })}
        >
          Range end here
        </button>
        <button
          type="button"
          class="button button--quiet"
          disabled={!view.range}
          onClick={() => eng?.setRange(null)}
        >
          Deselect range
        </button>
        {!reviewOf && (
          <button type="button" class="button" aria-keyshortcuts="R" onClick={labelRange}>
            {view.range ? `Label frames ${view.range.start}–${view.range.end}` : "Label from the start"}
          </button>
        )}
        <span class="muted">
          Labeled {labeled} of {drive.nFrames} frames
        </span>
        {stats.samples.recorded > 0 && (
          <span class="muted" aria-label="Interpolated on this page">
            {pct(sessionDropped.share)} interpolated (never drawn) of the {stats.samples.recorded} samples
            recorded on this page
          </span>
        )}
      </fieldset>

      {!reviewOf && (
        <fieldset class="range" aria-label="Undo and clear" disabled={!ready || edit.busy}>
          <button type="button" class="button button--quiet" aria-keyshortcuts="U" onClick={undoTake}>
            Undo last take
          </button>
          <button
            type="button"
            class="button button--quiet"
            aria-keyshortcuts="Delete"
            disabled={!view.range}
            onClick={clearRange}
          >
            {view.range ? `Clear labels ${view.range.start}–${view.range.end}` : "Clear labels in range"}
          </button>
          <button type="button" class="button button--quiet" aria-keyshortcuts="Shift+U" onClick={undoEdit}>
            Undo last undo/clear
          </button>
          {edit.text && (
            <span
              role={edit.bad ? "alert" : "status"}
              aria-label="Edit result"
              class={edit.bad ? "error" : "muted"}
            >
              {edit.text}
            </span>
          )}
        </fieldset>
      )}

      {review.status === "rejected" && (
        <p role="alert" aria-label="Review" class="review-note">
          A reviewer sent this drive back: {quoted(review.comment)} Fix it, then mark it complete again.
        </p>
      )}
      {!reviewOf && (
        <div class="label__complete">
          <button
            type="button"
            class="button"
            disabled={!ready || done.busy}
            onClick={() => void markComplete()}
          >
            {done.busy ? "Saving…" : done.at ? "Mark complete again" : "Mark labeling complete"}
          </button>
          {confirmLow && (
            <span role="alertdialog" aria-label="Complete below full coverage" class="confirm">
              Only {share(labeled, drive.nFrames)} of the frames are labeled ({labeled} of {drive.nFrames}).
              Complete anyway?{" "}
              <button type="button" class="button" onClick={() => void markComplete(true)}>
                Complete anyway
              </button>{" "}
              <button type="button" class="button button--quiet" onClick={() => setConfirmLow(false)}>
                Keep labeling
              </button>
            </span>
          )}
          {done.at && (
            <span role="status" aria-label="Completion" class="badge badge--ok">
              Completed {new Date(done.at).toLocaleString()}
            </span>
          )}
          {!done.at && !done.error && (
            <span class="muted">
              When you are done with this drive: it then counts as labeled in your queue and on the team
              dashboard.
            </span>
          )}
          {done.error && (
            <span role="alert" class="error">
              {done.error}
            </span>
          )}
          {done.at && next && <Link href={`/label/${next.driveId}`}>Next drive: {next.name}</Link>}
          {done.at && <Link href="/label">Back to the queue</Link>}
        </div>
      )}

      <details class="diagnostics">
        <summary>Playback diagnostics</summary>
        <dl aria-label="Playback diagnostics">
          <dt>Late frames</dt>
          <dd data-testid="late-frames">{stats.late}</dd>
          <dt>Waits for frames</dt>
          <dd data-testid="stalls">{`${stats.stalls} (${(stats.stalledMs / 1000).toFixed(1)} s)`}</dd>
          <dt>Last seek</dt>
          <dd data-testid="seek-ms">{stats.seekMs === null ? "–" : `${stats.seekMs.toFixed(0)} ms`}</dd>
          <dt>Slowest seek</dt>
          <dd data-testid="max-seek-ms">{`${stats.maxSeekMs.toFixed(0)} ms`}</dd>
          <dt>Interpolated frames (never drawn)</dt>
          <dd data-testid="interpolated">
            {`${pct(sessionDropped.share)} (${stats.samples.interpolated} of ${stats.samples.recorded}); last take ${pct(takeDropped.share)}`}
          </dd>
        </dl>
      </details>

      <HelpOverlay open={help} onClose={() => setHelp(false)} />
      <InputSettingsDialog
        open={inputOpen}
        settings={settings}
        onClose={() => setInputOpen(false)}
        onSave={saveSettings}
      />
    </section>
  );
}
