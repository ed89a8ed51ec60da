// The Drive page's input: the stick (gamepad, else arrow keys) read on every animation frame and
// sent when it moves, and the keyboard (Space starts, pauses, resumes; Shift is the takeover button).
import { type MutableRef, useEffect } from "preact/hooks";
import {
  getInputSettings,
  inputState,
  keyDown,
  keyUp,
  pollInput,
  releaseAll,
} from "../../lib/labeling/input";
import {
  asksForWheel,
  changed,
  type DriveState,
  type DriveStats,
  type FrameHeader,
  type TakeoverRule,
} from "../../lib/driving/protocol";
import { isTyping } from "./steerer";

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
    // eslint-disable-next-line react-hooks/exhaustive-deps -- as above
  }, [inputOpen]);
}
