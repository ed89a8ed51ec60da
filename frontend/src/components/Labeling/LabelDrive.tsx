import { useCallback, useEffect, useRef, useState } from "preact/hooks";
import type { UserPublic } from "../../api/client";
import { errorMessage } from "../../api/errors";
import { labelEdits, labelingApi } from "../../lib/labeling/client";
import type { DriveInfo, QueueItem } from "../../lib/labeling/api";
import { SPEEDS } from "../../lib/labeling/clock";
import { LabelingEngine, type Range } from "../../lib/labeling/engine";
import { FrameCache, type FrameHealth } from "../../lib/labeling/frames";
import { keyDown, keyUp, releaseAll, setInputSettings } from "../../lib/labeling/input";
import { clamp, DEFAULT_SETTINGS, type InputSettings, normalizeSettings } from "../../lib/labeling/mapping";
import type { Sample } from "../../lib/labeling/sampler";
import { SampleSender, type SenderStatus } from "../../lib/labeling/sender";
import { IdbSampleStore, type Scope } from "../../lib/labeling/store";
import { Link } from "../Link/Link";
import { completedAt, completePass, thumbnailStrip } from "./extras";
import { HelpOverlay } from "./HelpOverlay";
import { InputSettingsDialog } from "./InputSettingsDialog";
import { SaveIndicator } from "./SaveIndicator";
import { SteeringWheel, type WheelHandle } from "./SteeringWheel";
import type { ThumbStrip } from "./thumbnails";
import { Timeline, type TimelineHandle } from "./Timeline";
import "./labeling.css";

interface Props {
  driveId: number;
  user: UserPublic;
  /** Review mode: replay this annotator's labels, read-only (no pass opened, nothing recorded). */
  reviewOf?: string | null;
}

interface Session {
  drive: DriveInfo;
  scope: Scope;
  rangeDeg: number;
  store: IdbSampleStore;
  sender: SampleSender;
  /** Corrections in degrees per frame (server's, then this page's), NaN = unlabeled. */
  correctionDeg: Float32Array;
  feedback: Float32Array;
}

interface ViewState {
  frame: number;
  playing: boolean;
  speed: number;
  recording: boolean;
  range: Range | null;
  source: string;
  buffering: boolean;
}

// Not "saved" before the sender has looked in the buffer (see saveText).
const INITIAL_STATUS: SenderStatus = { buffered: 0, state: "saving", reason: null, retryAt: null, failures: 0 };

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

function isTyping(target: EventTarget | null): boolean {
  const el = target as HTMLElement | null;
  if (!el || !el.tagName) return false;
  return el.isContentEditable || ["INPUT", "SELECT", "TEXTAREA"].includes(el.tagName);
}

/** Replays one drive and records the annotator's corrections frame by frame. */
export function LabelDrive({ driveId, user, reviewOf = null }: Props) {
  const [session, setSession] = useState<Session | null>(null);
  const [error, setError] = useState<string | null>(null);
  const [settings, setSettings] = useState<InputSettings>(DEFAULT_SETTINGS);
  const [status, setStatus] = useState<SenderStatus>(INITIAL_STATUS);
  const [view, setView] = useState<ViewState>({
    frame: 0,
    playing: false,
    speed: 1,
    recording: true,
    range: null,
    source: "none",
    buffering: false,
  });
  const [version, setVersion] = useState(0);
  const [help, setHelp] = useState(false);
  const [inputOpen, setInputOpen] = useState(false);
  const [stats, setStats] = useState({ late: 0, stalls: 0, stalledMs: 0, seekMs: null as number | null, maxSeekMs: 0 });
  const [frameHealth, setFrameHealth] = useState<FrameHealth>({ failures: 0, reason: null, retryAt: null });
  const [now, setNow] = useState(Date.now());
  const [ready, setReady] = useState(false);
  const [thumbs, setThumbs] = useState<ThumbStrip | null>(null);
  const [done, setDone] = useState<{ at: string | null; busy: boolean; error: string | null }>({ at: null, busy: false, error: null });
  /** Asking "complete below 100 %?" before marking complete. */
  const [confirmLow, setConfirmLow] = useState(false);
  const [next, setNext] = useState<QueueItem | null>(null);
  /** This drive's queue entry: the reviewer's verdict on the last completed pass. */
  const [review, setReview] = useState<{ status: QueueItem["reviewStatus"]; comment: string }>({ status: null, comment: "" });
  /** Undo / clear: busy, and what the last one did (or why it failed). */
  const [edit, setEdit] = useState<{ busy: boolean; text: string | null; bad: boolean }>({ busy: false, text: null, bad: false });
  /** The frames recorded in the last take (one stretch of playback while recording). */
  const take = useRef<{ start: number; end: number } | null>(null);
  const wasPlaying = useRef(false);

  const canvas = useRef<HTMLCanvasElement>(null);
  const engine = useRef<LabelingEngine | null>(null);
  const frameCache = useRef<FrameCache | null>(null);
  const wheel = useRef<WheelHandle | null>(null);
  const timeline = useRef<TimelineHandle | null>(null);

  // Load the drive, the annotator's settings and labels, open the buffer and start sending.
  useEffect(() => {
    let cancelled = false;
    let started: Session | null = null;
    const onOnline = () => {
      started?.sender.nudge();
      frameCache.current?.retryNow();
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
          : await labelingApi.openPassFor(driveId, s, async (passId) => (await store.nextSeq({ driveId, passId })) > 0);
        const scope = { driveId, passId: pass.passId };
        if (!reviewOf) await store.raiseSeq(scope, pass.nextSeq);
        const [correctionDeg, feedback] = await Promise.all([
          labelingApi.corrections(driveId, drive.nFrames, reviewOf ?? user.username),
          labelingApi.feedback(driveId, drive.nFrames),
        ]);
        const sender = new SampleSender({ store, post: (b, signal) => labelingApi.postBatch(b, signal), onStatus: setStatus });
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

  const onSamples = useCallback(
    (samples: Sample[]) => {
      const s = session;
      if (!s || samples.length === 0) return;
      const inDeg = samples.map((x) => ({ ...x, c: clamp(x.c) * s.rangeDeg }));
      for (const x of inDeg) s.correctionDeg[x.frame] = x.c;
      const t = take.current ?? { start: Number.POSITIVE_INFINITY, end: -1 };
      for (const x of inDeg) {
        t.start = Math.min(t.start, x.frame);
        t.end = Math.max(t.end, x.frame);
      }
      take.current = t;
      s.sender.added(inDeg.length);
      void s.store.add(s.scope, inDeg);
    },
    [session],
  );

  // The player: created once the drive and the canvas are there.
  useEffect(() => {
    const s = session;
    const c = canvas.current;
    if (!s || !c) return;
    let frames: FrameCache | null = null;
    let disposed = false;
    let lastUi = 0;
    const create = (cache: FrameCache | null) => {
      const e = new LabelingEngine({
        drive: { nFrames: s.drive.nFrames, times: s.drive.times, theta: s.drive.theta, thetaMaxDeg: s.drive.thetaMaxDeg, fps: s.drive.fps },
        frames: cache,
        canvas: c,
        onSamples,
        drawPlaceholder: drawNoImage(s.drive),
        onFrame: (v) => {
          if (v.playing && !wasPlaying.current && v.recording) take.current = null; // a new take
          wasPlaying.current = v.playing;
          const theta = (s.drive.theta[v.frame] ?? 0) * s.drive.thetaMaxDeg;
          wheel.current?.update(theta, v.input.value * s.rangeDeg);
          timeline.current?.setFrame(v.frame);
          const t = performance.now();
          if (t - lastUi > 100) {
            lastUi = t;
            const next: ViewState = {
              frame: v.frame,
              playing: v.playing,
              speed: v.speed,
              recording: v.recording,
              range: v.range,
              source: v.input.source,
              buffering: v.buffering,
            };
            setView((old) => ((Object.keys(next) as (keyof ViewState)[]).every((k) => old[k] === next[k]) ? old : next));
          }
        },
      });
      engine.current = e;
      if (reviewOf) e.setRecording(false);
      e.start();
      e.seek(0);
      setReady(true);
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
        (e) => setError(errorMessage(e, "Could not load the frame index.")),
      );
    } else {
      create(null);
    }
    return () => {
      disposed = true;
      engine.current?.destroy();
      engine.current = null;
      frameCache.current = null;
      setReady(false);
    };
  }, [session, onSamples]);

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
        throw new Error(`${s.sender.current.buffered} corrections are not saved yet; try again once they are.`);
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

  // Once everything is saved, the server's feedback for the new labels (the timeline's feedback trace).
  useEffect(() => {
    const s = session;
    if (!s || status.state !== "saved") return;
    let stale = false;
    const id = setTimeout(() => {
      labelingApi.feedback(s.drive.id, s.drive.nFrames).then(
        (f) => {
          if (!stale) s.feedback.set(f);
        },
        () => {},
      );
    }, 300);
    return () => {
      stale = true;
      clearTimeout(id);
    };
  }, [session, status.state]);

  // Timeline traces and diagnostics, a few times a second.
  useEffect(() => {
    const id = setInterval(() => {
      setVersion((v) => v + 1);
      setNow(Date.now());
      const st = engine.current?.stats;
      if (st) setStats({ late: st.lateFrames, stalls: st.stalls, stalledMs: st.stalledMs, seekMs: st.lastSeekMs, maxSeekMs: st.maxSeekMs });
      const h = frameCache.current?.health;
      if (h) setFrameHealth((old) => (old.failures === h.failures && old.reason === h.reason && old.retryAt === h.retryAt ? old : h));
    }, 500);
    return () => clearInterval(id);
  }, []);

  // Keyboard: shortcuts and the arrow-key fallback.
  useEffect(() => {
    const down = (e: KeyboardEvent) => {
      if (isTyping(e.target) || help || inputOpen || e.ctrlKey || e.metaKey || e.altKey) return;
      if (e.key === "?") {
        e.preventDefault();
        setHelp(true);
        return;
      }
      const eng = engine.current;
      if (!eng) return;
      if (e.key === "ArrowLeft" || e.key === "ArrowRight") {
        e.preventDefault();
        if (eng.playing) keyDown(e.key);
        else eng.step(e.key === "ArrowLeft" ? -1 : 1);
        return;
      }
      const actions: Record<string, () => void> = {
        " ": () => eng.togglePlay(),
        ",": () => eng.step(-1),
        ".": () => eng.step(1),
        "[": () => eng.speedStep(-1),
        "]": () => eng.speedStep(1),
        Home: () => eng.seek(0),
        End: () => eng.seek(eng.clock.length - 1),
        r: () => labelRange(),
        R: () => labelRange(),
        "+": () => timeline.current?.zoom(0.5),
        "=": () => timeline.current?.zoom(0.5),
        "-": () => timeline.current?.zoom(2),
        "0": () => timeline.current?.reset(),
        u: () => editKeys.current.undoTake(),
        U: () => editKeys.current.undoEdit(),
        Delete: () => editKeys.current.clearRange(),
      };
      const act = actions[e.key];
      if (act) {
        e.preventDefault();
        if (e.key === " " && e.repeat) return;
        act();
      }
    };
    const up = (e: KeyboardEvent) => {
      if (keyUp(e.key)) e.preventDefault();
      // Space is play/pause even on a focused button (a button activates on keyup).
      else if (e.key === " " && !isTyping(e.target)) e.preventDefault();
    };
    const blur = () => releaseAll();
    window.addEventListener("keydown", down);
    window.addEventListener("keyup", up);
    window.addEventListener("blur", blur);
    return () => {
      window.removeEventListener("keydown", down);
      window.removeEventListener("keyup", up);
      window.removeEventListener("blur", blur);
      releaseAll();
    };
  }, [help, inputOpen]);

  // Undo and clear go to the server (which keeps the history); the timeline then shows its labels.
  const runEdit = async (what: string, call: (s: Session) => Promise<{ changedFrames: number; start: number; end: number }>) => {
    const s = session;
    if (!s || edit.busy || reviewOf) return;
    engine.current?.pause();
    setEdit({ busy: true, text: null, bad: false });
    try {
      await s.sender.flush();
      if (s.sender.current.buffered > 0) throw new Error("corrections are still being saved; try again once they are");
      const r = await call(s);
      s.correctionDeg.set(await labelingApi.corrections(s.drive.id, s.drive.nFrames, user.username));
      take.current = null;
      setVersion((v) => v + 1);
      setEdit({ busy: false, text: `${what}: frames ${r.start}–${r.end} (${r.changedFrames} changed).`, bad: false });
    } catch (e) {
      setEdit({ busy: false, text: `${what} failed: ${errorMessage(e, "no answer from the server")}`, bad: true });
    }
  };
  const undoTake = () => {
    const t = take.current;
    if (!t || t.end < 0) {
      setEdit({ busy: false, text: "Nothing recorded on this page yet to undo.", bad: true });
      return;
    }
    void runEdit("Undid the last take", (s) => labelEdits.edit(s.drive.id, "revert", t.start, t.end));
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
  const editKeys = useRef({ undoTake, clearRange, undoEdit });
  editKeys.current = { undoTake, clearRange, undoEdit };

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
  for (let i = 0; i < correctionNorm.length; i++) correctionNorm[i] = (session.correctionDeg[i] as number) / session.rangeDeg;
  const labeled = session.correctionDeg.reduce((n, v) => (Number.isNaN(v) ? n : n + 1), 0);

  return (
    <section class="page label" aria-labelledby="page-title">
      <header class="label__header">
        <h1 id="page-title">{drive.name}</h1>
        {reviewOf ? (
          <p class="badge" aria-label="Reviewing">
            Reviewing {reviewOf}'s labels (read-only) · <Link href="/review">Back to the review queue</Link>
          </p>
        ) : (
          <SaveIndicator status={status} now={now} />
        )}
      </header>
      <FramesBanner buffering={view.buffering} health={frameHealth} frame={view.frame} />
      <div class="label__main">
        <div class="label__video">
          <canvas ref={canvas} class="label__canvas" role="img" aria-label={`Frame ${view.frame} of ${drive.nFrames}`} width={640} height={360} />
        </div>
        <aside class="label__side">
          <SteeringWheel handle={(h) => (wheel.current = h)} rangeDeg={session.rangeDeg} />
          <p class="muted">Input: {view.source === "none" ? "no input (connect a gamepad, or use ← →)" : view.source}</p>
          <div class="label__buttons">
            <button type="button" class="button button--quiet" onClick={() => setInputOpen(true)}>
              Input settings
            </button>
            <button type="button" class="button button--quiet" onClick={() => setHelp(true)} aria-keyshortcuts="?">
              Help
            </button>
          </div>
        </aside>
      </div>

      <fieldset class="controls" aria-label="Playback" disabled={!ready}>
        <button type="button" class="button button--quiet" aria-label="Step back one frame" aria-keyshortcuts="," onClick={() => eng?.step(-1)}>
          ◀︎|
        </button>
        <button type="button" class="button" aria-keyshortcuts="Space" onClick={() => eng?.togglePlay()}>
          {view.playing ? "Pause" : "Play"}
        </button>
        <button type="button" class="button button--quiet" aria-label="Step forward one frame" aria-keyshortcuts="." onClick={() => eng?.step(1)}>
          |▶︎
        </button>
        <label class="controls__speed">
          Speed{" "}
          <select
            aria-label="Speed"
            value={String(view.speed)}
            onChange={(e) => eng?.setSpeed(Number((e.currentTarget as HTMLSelectElement).value))}
          >
            {SPEEDS.map((s) => (
              <option key={s} value={String(s)}>
                {s}×
              </option>
            ))}
          </select>
        </label>
        <label class="controls__check" hidden={!!reviewOf}>
          <input type="checkbox" checked={view.recording} onChange={(e) => eng?.setRecording((e.currentTarget as HTMLInputElement).checked)} />
          Record corrections
        </label>
        <span class="controls__pos" aria-live="off">
          Frame <output aria-label="Current frame">{view.frame}</output> / {drive.nFrames - 1} · {(view.frame / drive.fps).toFixed(2)} s
        </span>
      </fieldset>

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
      />

      <fieldset class="range" aria-label="Range" disabled={!ready}>
        <button type="button" class="button button--quiet" onClick={() => eng?.setRange({ start: eng.frame, end: Math.max(eng.frame, eng.range?.end ?? drive.nFrames - 1) })}>
          Range start here
        </button>
        <button type="button" class="button button--quiet" onClick={() => eng?.setRange({ start: Math.min(eng.frame, eng.range?.start ?? 0), end: eng.frame })}>
          Range end here
        </button>
        <button type="button" class="button button--quiet" disabled={!view.range} onClick={() => eng?.setRange(null)}>
          Clear range
        </button>
        <button type="button" class="button" aria-keyshortcuts="R" onClick={labelRange} hidden={!!reviewOf}>
          {view.range ? `Label frames ${view.range.start}–${view.range.end}` : "Label from the start"}
        </button>
        <span class="muted">
          Labeled {labeled} of {drive.nFrames} frames
        </span>
      </fieldset>

      <fieldset class="range" aria-label="Undo and clear" disabled={!ready || edit.busy} hidden={!!reviewOf}>
        <button type="button" class="button button--quiet" aria-keyshortcuts="U" onClick={undoTake}>
          Undo last take
        </button>
        <button type="button" class="button button--quiet" aria-keyshortcuts="Delete" disabled={!view.range} onClick={clearRange}>
          {view.range ? `Clear labels ${view.range.start}–${view.range.end}` : "Clear range"}
        </button>
        <button type="button" class="button button--quiet" aria-keyshortcuts="Shift+U" onClick={undoEdit}>
          Undo last undo/clear
        </button>
        {edit.text && (
          <span role={edit.bad ? "alert" : "status"} aria-label="Edit result" class={edit.bad ? "error" : "muted"}>
            {edit.text}
          </span>
        )}
      </fieldset>

      {review.status === "rejected" && (
        <p role="alert" aria-label="Review" class="review-note">
          A reviewer sent this drive back: “{review.comment}”. Fix it, then mark it complete again.
        </p>
      )}
      <div class="label__complete" hidden={!!reviewOf}>
        <button type="button" class="button" disabled={!ready || done.busy} onClick={() => void markComplete()}>
          {done.busy ? "Saving…" : done.at ? "Mark complete again" : "Mark labeling complete"}
        </button>
        {confirmLow && (
          <span role="alertdialog" aria-label="Complete below full coverage" class="confirm">
            Only {Math.floor((labeled / Math.max(1, drive.nFrames)) * 100)} % of the frames are labeled ({labeled} of {drive.nFrames}). Complete anyway?{" "}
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
        {!done.at && !done.error && <span class="muted">When you are done with this drive: it then counts as labeled in your queue and on the team dashboard.</span>}
        {done.error && (
          <span role="alert" class="error">
            {done.error}
          </span>
        )}
        {done.at && next && <Link href={`/label/${next.driveId}`}>Next drive: {next.name}</Link>}
        {done.at && <Link href="/label">Back to the queue</Link>}
      </div>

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
        </dl>
      </details>

      <HelpOverlay open={help} onClose={() => setHelp(false)} />
      <InputSettingsDialog open={inputOpen} settings={settings} onClose={() => setInputOpen(false)} onSave={saveSettings} />
    </section>
  );
}

/**
 * Says loudly that playback waits for frames (and that nothing is recorded meanwhile), or
 * that frames cannot be fetched: apart from the save badge, which is about corrections.
 */
function FramesBanner({ buffering, health, frame }: { buffering: boolean; health: FrameHealth; frame: number }) {
  const failing = health.failures > 0;
  if (!buffering && !failing) return null;
  const wait = health.retryAt === null ? null : Math.max(0, Math.ceil((health.retryAt - performance.now()) / 1000));
  const why = failing ? `Frames unavailable (${health.reason ?? "unknown error"})${wait === null ? "" : `, retrying in ${wait} s`}.` : "Loading frames…";
  const what = buffering ? ` Playback is paused on frame ${frame} and no corrections are recorded until the frames are back; it goes on by itself.` : "";
  return (
    <p role="alert" aria-label="Frames" class={`frames-banner${failing ? " frames-banner--bad" : ""}`} data-state={failing ? "unavailable" : "loading"}>
      {why}
      {what}
    </p>
  );
}
