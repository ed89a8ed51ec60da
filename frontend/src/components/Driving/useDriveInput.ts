// The Drive page's input: the stick (gamepad, else arrow keys) read on every animation frame and
// sent when it moves, and the keyboard (Space starts, pauses, resumes; Shift is the takeover button)
// on the shared shortcut hook.
import { type MutableRef, useEffect, useRef } from "preact/hooks";
import { type ShortcutMap, type ShortcutOptions, useShortcuts } from "../../hooks/useShortcuts";
import { getInputSettings, inputState, keyDown, pollInput } from "../../lib/labeling/input";
import {
  asksForWheel,
  changed,
  type DriveState,
  type DriveStats,
  type FrameHeader,
  type TakeoverRule,
} from "../../lib/driving/protocol";

/** What the HUD shows, refreshed at most every 100 ms. */
export interface Hud {
  t: number;
  k: number;
  theta: number;
  stick: number;
  p95: number | null;
  late: number;
  takeoverP95: number | null;
  modelTheta: number | null;
}

export const EMPTY_HUD: Hud = {
  t: 0,
  k: 0,
  theta: 0,
  stick: 0,
  p95: null,
  late: 0,
  takeoverP95: null,
  modelTheta: null,
};

export function useDriveInput({
  socket,
  stateRef,
  stats,
  rule,
  last,
  shiftHeld,
  inputOpen,
  send,
  setHud,
}: {
  socket: MutableRef<WebSocket | null>;
  stateRef: MutableRef<DriveState>;
  stats: MutableRef<DriveStats>;
  rule: MutableRef<TakeoverRule | null>;
  last: MutableRef<FrameHeader | null>;
  shiftHeld: MutableRef<boolean>;
  inputOpen: boolean;
  send: (msg: object) => void;
  setHud: (hud: Hud) => void;
}): void {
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
    // once: the refs are the component's own and send reads socket.current when called
    // eslint-disable-next-line react-hooks/exhaustive-deps
  }, []);

  // Keyboard: arrows steer (the labeling fallback), Space starts / pauses / resumes, Shift is the
  // takeover button. A focused select keeps its keys: the save form's Kind is chosen with the
  // arrows, and steering from it would change the kind instead of (or as well as) the car.
  const keys = useRef<ShortcutMap>({ down: {} });
  keys.current = driveKeys(stateRef, shiftHeld, send);
  useShortcuts(keys, inputOpen, DRIVE_SHORTCUTS);
}

/** How the Drive page's shortcuts treat focus: a select keeps its keys (see above). */
export const DRIVE_SHORTCUTS: ShortcutOptions = { selectsKeepKeys: true };

/** The Drive page's keys, for useShortcuts. */
export function driveKeys(
  stateRef: MutableRef<DriveState>,
  shiftHeld: MutableRef<boolean>,
  send: (msg: object) => void,
): ShortcutMap {
  const togglePause = () => {
    const s = stateRef.current;
    if (s === "ready") send({ type: "start" });
    else if (s === "running" || s === "countdown") send({ type: "pause" });
    else if (s === "paused") send({ type: "resume" });
  };
  return {
    down: {
      ArrowLeft: () => keyDown("ArrowLeft"),
      ArrowRight: () => keyDown("ArrowRight"),
      Shift: () => (shiftHeld.current = true),
      " ": togglePause,
    },
    up: { Shift: () => (shiftHeld.current = false) },
    blur: () => (shiftHeld.current = false),
  };
}
