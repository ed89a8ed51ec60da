import { useEffect, useRef, useState } from "preact/hooks";
import type { components } from "../../api/schema";
import { labelingApi } from "../../lib/labeling/client";
import { getInputSettings, setInputSettings } from "../../lib/labeling/input";
import { DEFAULT_SETTINGS, type InputSettings, normalizeSettings } from "../../lib/labeling/mapping";
import {
  type DriveState,
  DriveStats,
  driveUrl,
  endReason,
  type FrameHeader,
  type Hello,
  parseFrame,
  type Pilot,
  type ServerMessage,
  type TakeoverRule,
} from "../../lib/driving/protocol";
import { InputSettingsDialog } from "../Labeling/InputSettingsDialog";
import { DriveHelp, DriveHud } from "./DriveHud";
import { DriveSave, type SavedDrive } from "./DriveSave";
import { afterClose, type Resume } from "./reconnect";
import { drawSteerer, steererText } from "./steerer";
import { EMPTY_HUD, type Hud, useDriveInput } from "./useDriveInput";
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
  const [saved, setSaved] = useState<SavedDrive | null>(null);
  const [hud, setHud] = useState<Hud>(EMPTY_HUD);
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

  useDriveInput({ socket, stateRef, stats, rule, last, shiftHeld, inputOpen, send, setHud });

  const saveSettings = async (next: InputSettings): Promise<string | null> => {
    try {
      await labelingApi.saveSettings(next);
      setSettings(next);
      return null;
    } catch (e) {
      return e instanceof Error ? e.message : "Could not save the settings.";
    }
  };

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
        <DriveHud hud={hud} along={along} thetaMaxDeg={options.theta_max_deg} steererEl={steererEl} />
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
        <DriveSave
          along={along}
          kinds={options.kinds}
          state={state}
          saved={saved}
          onSave={(kind, name) => send(along ? { type: "save", name } : { type: "save", kind, name })}
          initialKind={initialKind}
        />
        {notice && (
          <p role="status" aria-label="Connection">
            {notice}
          </p>
        )}
        {error && (
          <p role="alert" class="error">
            {error}
          </p>
        )}
        <DriveHelp
          along={along}
          pilot={pilot}
          threshold={rule.current?.threshold ?? settings.takeoverThreshold}
          holdS={rule.current?.hold_s ?? settings.takeoverHoldS}
          button={settings.takeoverButton}
          track={track}
          seed={seed}
        />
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
