import { useEffect, useRef, useState } from "preact/hooks";
import type { components } from "../../api/schema";
import { labelingApi } from "../../lib/labeling/client";
import {
  getInputSettings,
  inputState,
  keyDown,
  keyUp,
  pollInput,
  releaseAll,
  setInputSettings,
} from "../../lib/labeling/input";
import { DEFAULT_SETTINGS, type InputSettings, normalizeSettings } from "../../lib/labeling/mapping";
import {
  asksForWheel,
  changed,
  type DriveState,
  DriveStats,
  driveUrl,
  endReason,
  type FrameHeader,
  type Hello,
  parseFrame,
  type Pilot,
  type ServerMessage,
  type Steerer,
  type TakeoverRule,
} from "../../lib/driving/protocol";
import { InputSettingsDialog } from "../Labeling/InputSettingsDialog";
import { afterClose, type Resume } from "./reconnect";
import { Link } from "../Link/Link";
import "./driving.css";

export type DriveSimOptions = components["schemas"]["DriveSimOptions"];

interface Props {
  projectId: number;
  options: DriveSimOptions;
  track: string;
  seed: number;
  kind: string;
  /** Drive along with this model of the project (it steers, you take the wheel); null: drive yourself. */
  modelId?: number | null;
  /** The live round's drive-along task this drives for (backend/services/drive_along_tasks.py). */
  taskId?: number | null;
  onLeave: () => void;
}

declare global {
  interface Window {
    /** The running drive's numbers, for bench/browser_drive_latency.py. */
    __backseatDrive?: DriveStats;
  }
}

/** A drive-along's hello also names its session, which a dropped socket reconnects to
 * (backend/services/drive_parking.py), and whether this connection resumed it. */
type SessionHello = Hello & { session?: string | null; resume_s?: number | null; resumed?: boolean };

function steererText(who: Steerer | null | undefined): string {
  return who === "person" ? "You" : who === "model" ? "Model" : "–";
}

/** Who steered the step that made the frame, drawn onto the frame itself so the two never disagree. */
function drawSteerer(ctx: CanvasRenderingContext2D, who: Steerer | null | undefined): void {
  if (!who) return;
  const text = who === "person" ? "YOU STEER" : "MODEL STEERS";
  ctx.font = "bold 22px sans-serif";
  const w = ctx.measureText(text).width + 20;
  ctx.fillStyle = who === "person" ? "rgba(200, 60, 20, 0.85)" : "rgba(20, 90, 160, 0.85)";
  ctx.fillRect(10, 10, w, 34);
  ctx.fillStyle = "#fff";
  ctx.fillText(text, 20, 35);
}

function isTyping(target: EventTarget | null): boolean {
  return (
    target instanceof HTMLInputElement ||
    target instanceof HTMLSelectElement ||
    target instanceof HTMLTextAreaElement
  );
}

/**
 * One driving session on the simulator socket: the server steps the car and streams frames,
 * this component draws them and sends the stick (the labeling app's input code and settings).
 */
export function DriveSim({
  projectId,
  options,
  track,
  seed,
  kind: initialKind,
  modelId = null,
  taskId = null,
  onLeave,
}: Props) {
  const canvas = useRef<HTMLCanvasElement>(null);
  const socket = useRef<WebSocket | null>(null);
  const stats = useRef(new DriveStats(1000 / options.fps));
  const stateRef = useRef<DriveState>("connecting");
  const [state, setState] = useState<DriveState>("connecting");
  const [count, setCount] = useState<number | null>(null);
  const [reason, setReason] = useState<string | null>(null);
  const [error, setError] = useState<string | null>(null);
  const [saved, setSaved] = useState<{ id: number; name: string; n_frames: number } | null>(null);
  const [hud, setHud] = useState({
    t: 0,
    k: 0,
    theta: 0,
    stick: 0,
    p95: null as number | null,
    late: 0,
    takeoverP95: null as number | null,
    modelTheta: null as number | null,
  });
  const [kind, setKind] = useState(initialKind);
  const [name, setName] = useState("");
  const [settings, setSettings] = useState<InputSettings>(getInputSettings());
  const [inputOpen, setInputOpen] = useState(false);
  const last = useRef<FrameHeader | null>(null);
  // A drive-along's model and takeover rule, from the server's hello.
  const [pilot, setPilot] = useState<Pilot | null>(null);
  const rule = useRef<TakeoverRule | null>(null);
  const steererEl = useRef<HTMLElement>(null);
  const shiftHeld = useRef(false);
  const along = modelId !== null;
  // A drive-along whose socket drops reconnects to the same session: bumping `link` reopens it.
  const resume = useRef<Resume | null>(null);
  const [link, setLink] = useState(0);
  const [notice, setNotice] = useState<string | null>(null);

  const send = (msg: object) => {
    const ws = socket.current;
    if (ws && ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify(msg));
  };

  // The input settings are the annotator's labeling settings (same device, axis, calibration).
  useEffect(() => {
    void labelingApi
      .loadSettings()
      .then((saved) => setSettings(normalizeSettings(saved)))
      .catch(() => setSettings(DEFAULT_SETTINGS));
  }, []);
  // Applied here, after the dialog's own effects (a parent's run after its children's): the
  // dialog's cleanup puts back the settings it was last rendered with.
  useEffect(() => setInputSettings(settings), [settings]);

  // The socket: frames are drawn in order as they decode; state messages drive the page.
  useEffect(() => {
    const st = new DriveStats(1000 / options.fps);
    stats.current = st;
    window.__backseatDrive = st;
    const back = resume.current?.lostAt != null ? resume.current : null;
    const url = driveUrl(window.location, projectId, track, seed, modelId, taskId);
    const ws = new WebSocket(back ? `${url}&session=${encodeURIComponent(back.token)}` : url);
    ws.binaryType = "arraybuffer";
    socket.current = ws;
    let drawn = -1;
    let retry = 0;
    ws.onmessage = (ev: MessageEvent) => {
      if (ev.data instanceof ArrayBuffer) {
        const { header, jpeg } = parseFrame(ev.data);
        const running = stateRef.current === "running";
        void createImageBitmap(new Blob([jpeg], { type: "image/jpeg" })).then((bmp) => {
          const c = canvas.current;
          if (!c || header.k < drawn) return bmp.close();
          drawn = header.k;
          const ctx = c.getContext("2d");
          ctx?.drawImage(bmp, 0, 0, c.width, c.height);
          bmp.close();
          if (ctx) drawSteerer(ctx, header.who);
          // with the frame, not at the HUD's rate: the page never says "you" on a model's frame
          if (steererEl.current) steererEl.current.textContent = steererText(header.who);
          st.shown(header, performance.now(), running);
          last.current = header;
        });
        return;
      }
      const msg = JSON.parse(String(ev.data)) as ServerMessage;
      if (msg.type === "error") {
        setError(msg.message);
        return;
      }
      if (msg.type === "hello") {
        setPilot(msg.model);
        rule.current = msg.takeover;
        const h = msg as SessionHello;
        resume.current = h.session
          ? { token: h.session, resumeS: h.resume_s ?? 0, lostAt: null, tries: 0 }
          : null;
        if (h.resumed)
          setNotice("Reconnected: the drive goes on from where it stopped. It is paused: Space resumes.");
        return;
      }
      setError(null);
      stateRef.current = msg.state;
      setState(msg.state);
      setCount(msg.state === "countdown" ? (msg.count ?? null) : null);
      if (msg.state !== "running") st.stopped();
      if (msg.state === "ended") setReason(msg.reason ?? null);
      if (msg.state === "countdown") {
        setReason(null);
        setSaved(null);
        setNotice(null);
      }
      if (msg.state === "saved" && msg.drive) setSaved(msg.drive);
    };
    ws.onclose = (ev: CloseEvent) => {
      const r = resume.current;
      const next = afterClose(r, ev.code, performance.now());
      if (next.retryMs !== null) {
        setNotice(`Connection lost: reconnecting to the same drive (try ${next.tries})…`);
        stateRef.current = "connecting";
        setState("connecting");
        retry = window.setTimeout(() => setLink((n) => n + 1), next.retryMs);
        return;
      }
      if (next.resumeFailed) {
        resume.current = null;
        setNotice(
          "The connection was lost and the drive could not be resumed; what you drove was saved as it was.",
        );
      }
      stateRef.current = "closed";
      setState("closed");
      if (ev.code >= 4000)
        setError((prev) => prev ?? (ev.reason || `The server closed the drive (${ev.code}).`));
    };
    return () => {
      window.clearTimeout(retry);
      ws.onclose = null;
      ws.close();
      socket.current = null;
    };
  }, [projectId, track, seed, options.fps, modelId, taskId, link]);

  // Every animation frame: read the stick (gamepad, else arrow keys) and send it when it moved.
  useEffect(() => {
    let raf = 0;
    let seq = 0;
    let lastSent: number | null = null;
    let lastButton = false;
    let asked = false;
    let lastHud = 0;
    let lastSocket: WebSocket | null = null;
    const loop = (now: number) => {
      raf = requestAnimationFrame(loop);
      if (socket.current !== lastSocket) {
        lastSocket = socket.current; // a reconnected socket: the server has the stick at rest
        lastSent = null;
      }
      const input = pollInput(now);
      const value = input.value;
      const button = !!input.buttons[getInputSettings().takeoverButton] || shiftHeld.current;
      if (
        (changed(value, lastSent) || button !== lastButton) &&
        socket.current?.readyState === WebSocket.OPEN
      ) {
        seq += 1;
        const at = performance.now();
        const running = stateRef.current === "running";
        if (running) stats.current.sent(seq, at);
        const r = rule.current;
        if (r) {
          // times a takeover from the input that asks for the wheel while the model has it
          const asks = asksForWheel(value, button, r.threshold);
          if (asks && !asked && running && last.current?.who !== "person")
            stats.current.takeoverSent(seq, at);
          if (!asks) stats.current.takeoverWithdrawn();
          asked = asks;
        }
        send({ type: "steer", value, seq, button });
        lastSent = value;
        lastButton = button;
      }
      if (now - lastHud > 100) {
        lastHud = now;
        const h = last.current;
        setHud({
          t: h?.t ?? 0,
          k: h?.k ?? 0,
          theta: h?.theta ?? 0,
          stick: inputState.value,
          p95: stats.current.percentile(95),
          late: stats.current.lateFrames,
          takeoverP95: stats.current.percentile(95, stats.current.takeoverLatencies),
          modelTheta: h?.model_theta ?? null,
        });
      }
    };
    raf = requestAnimationFrame(loop);
    return () => cancelAnimationFrame(raf);
  }, []);

  // Keyboard: arrows steer (the labeling fallback), Space starts / pauses / resumes.
  useEffect(() => {
    const togglePause = () => {
      const s = stateRef.current;
      if (s === "ready") send({ type: "start" });
      else if (s === "running" || s === "countdown") send({ type: "pause" });
      else if (s === "paused") send({ type: "resume" });
    };
    const down = (e: KeyboardEvent) => {
      if (isTyping(e.target) || inputOpen || e.ctrlKey || e.metaKey || e.altKey) return;
      if (e.key === "Shift") {
        shiftHeld.current = true; // the keyboard's takeover button
        return;
      }
      if (keyDown(e.key)) {
        e.preventDefault();
        return;
      }
      if (e.key === " ") {
        e.preventDefault();
        if (!e.repeat) togglePause();
      }
    };
    const up = (e: KeyboardEvent) => {
      if (e.key === "Shift") shiftHeld.current = false;
      if (keyUp(e.key)) e.preventDefault();
      else if (e.key === " " && !isTyping(e.target)) e.preventDefault();
    };
    const blur = () => {
      releaseAll();
      shiftHeld.current = false;
    };
    window.addEventListener("keydown", down);
    window.addEventListener("keyup", up);
    window.addEventListener("blur", blur);
    return () => {
      window.removeEventListener("keydown", down);
      window.removeEventListener("keyup", up);
      window.removeEventListener("blur", blur);
      releaseAll();
      shiftHeld.current = false;
    };
  }, [inputOpen]);

  const saveSettings = async (next: InputSettings): Promise<string | null> => {
    try {
      await labelingApi.saveSettings(next);
      setSettings(next);
      return null;
    } catch (e) {
      return e instanceof Error ? e.message : "Could not save the settings.";
    }
  };

  const canSave = (state === "paused" || state === "ended") && !saved;
  const thetaDeg = hud.theta * options.theta_max_deg;
  return (
    <section class="drive" aria-label="Driving">
      <div class="drive__screen">
        <canvas ref={canvas} width={640} height={480} class="drive__canvas" aria-label="Front camera" />
        {state === "connecting" && (
          <div class="drive__overlay">{resume.current?.lostAt != null ? "Reconnecting…" : "Connecting…"}</div>
        )}
        {state === "ready" && (
          <div class="drive__overlay">
            <button type="button" class="button" onClick={() => send({ type: "start" })}>
              Start driving
            </button>
            <span>or press Space</span>
          </div>
        )}
        {state === "countdown" && (
          <div class="drive__overlay drive__count" role="status" aria-label="Countdown">
            {count}
          </div>
        )}
        {state === "paused" && <div class="drive__overlay">Paused — Space to resume</div>}
        {state === "ended" && (
          <div class="drive__overlay" role="status">
            {endReason(reason)}
          </div>
        )}
      </div>
      <div class="drive__side">
        <p class="drive__state" role="status" aria-label="Drive state">
          {state}
        </p>
        <dl class="drive__hud">
          <dt>Time</dt>
          <dd aria-label="Drive time">{hud.t.toFixed(1)} s</dd>
          <dt>Frame</dt>
          <dd aria-label="Frame">{hud.k}</dd>
          <dt>Stick</dt>
          <dd aria-label="Stick">{hud.stick.toFixed(2)}</dd>
          {along && (
            <>
              <dt>Steering</dt>
              {/* no children: its text is set with each frame drawn, outside the render */}
              <dd aria-label="Who steers" ref={steererEl} />
              <dt>Model asks</dt>
              <dd>
                {hud.modelTheta === null ? "–" : `${(hud.modelTheta * options.theta_max_deg).toFixed(1)}°`}
              </dd>
            </>
          )}
          <dt>Wheels</dt>
          <dd>{thetaDeg.toFixed(1)}°</dd>
          <dt>Input → frame p95</dt>
          <dd aria-label="Latency p95">{hud.p95 === null ? "–" : `${hud.p95.toFixed(0)} ms`}</dd>
          <dt>Frames shown late</dt>
          <dd>{hud.late} (recorded at their time all the same)</dd>
          {along && (
            <>
              <dt>Takeover → frame p95</dt>
              <dd aria-label="Takeover latency p95">
                {hud.takeoverP95 === null ? "–" : `${hud.takeoverP95.toFixed(0)} ms`}
              </dd>
            </>
          )}
        </dl>
        <div class="drive__buttons">
          {(state === "running" || state === "countdown") && (
            <button type="button" class="button" onClick={() => send({ type: "pause" })}>
              Pause
            </button>
          )}
          {state === "paused" && (
            <button type="button" class="button" onClick={() => send({ type: "resume" })}>
              Resume
            </button>
          )}
          {state !== "connecting" && state !== "closed" && state !== "saving" && state !== "ready" && (
            <button type="button" class="button button--quiet" onClick={() => send({ type: "restart" })}>
              Restart
            </button>
          )}
          <button type="button" class="button button--quiet" onClick={() => setInputOpen(true)}>
            Input settings
          </button>
          <button type="button" class="button button--quiet" onClick={onLeave}>
            Change track
          </button>
        </div>
        <form
          class="card drive__save"
          aria-label="Save the drive"
          onSubmit={(e) => {
            e.preventDefault();
            send(along ? { type: "save", name } : { type: "save", kind, name });
          }}
        >
          {!along && (
            <label class="field">
              Kind
              <select value={kind} onChange={(e) => setKind((e.target as HTMLSelectElement).value)}>
                {options.kinds.map((k) => (
                  <option key={k.id} value={k.id}>
                    {k.label}
                  </option>
                ))}
              </select>
            </label>
          )}
          <label class="field">
            Name
            <input
              value={name}
              maxLength={200}
              placeholder={along ? "(default: model, track and seed)" : "(default: kind, track and seed)"}
              onInput={(e) => setName((e.target as HTMLInputElement).value)}
            />
          </label>
          <button type="submit" class="button" disabled={!canSave}>
            {state === "saving" ? "Saving…" : "Save drive"}
          </button>
          {!canSave && !saved && <span class="muted">Pause or finish the drive to save it.</span>}
        </form>
        {notice && (
          <p role="status" aria-label="Connection">
            {notice}
          </p>
        )}
        {saved && (
          <p role="status" aria-label="Saved drive">
            Saved as drive #{saved.id} “{saved.name}” ({saved.n_frames} frames
            {along ? ", with your labels" : ""}). <Link href={`/label/${saved.id}`}>Label it</Link>
          </p>
        )}
        {error && (
          <p role="alert" class="error">
            {error}
          </p>
        )}
        {along ? (
          <p class="muted">
            {pilot
              ? `${pilot.name} (model #${pilot.id}${pilot.round !== null ? `, round ${pilot.round}` : ""})`
              : "The model"}{" "}
            steers. Take the wheel by pushing the stick past{" "}
            {((rule.current?.threshold ?? settings.takeoverThreshold) * 100).toFixed(0)} % or holding button{" "}
            {settings.takeoverButton} (Shift on the keyboard); let go and the model steers again after{" "}
            {rule.current?.hold_s ?? settings.takeoverHoldS} s. Smaller stick moves are recorded as
            corrections, not applied. Space: start, pause, resume. Track {track}, seed {seed}.
          </p>
        ) : (
          <p class="muted">
            Steer with the gamepad (full stick = full lock) or hold ← →. Space: start, pause, resume. Track{" "}
            {track}, seed {seed}.
          </p>
        )}
      </div>
      <InputSettingsDialog
        open={inputOpen}
        settings={settings}
        onClose={() => setInputOpen(false)}
        onSave={saveSettings}
        takeover
      />
    </section>
  );
}
