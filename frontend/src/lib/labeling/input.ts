// The live correction input, as a plain module outside component state (MDN
// "Using the Gamepad API"): whoever runs the requestAnimationFrame loop calls
// pollInput(now) once per animation frame; components read `inputState` or
// subscribe at a low rate for display. Sources, highest priority first:
// a pointer dragging the wheel, a held arrow key (keyboard fallback), the gamepad.

import { DEFAULT_SETTINGS, dragToCorrection, type InputSettings, mapAxis, rampKeyboard } from "./mapping";

export type InputSource = "none" | "gamepad" | "keyboard" | "pointer";

export interface GamepadInfo {
  index: number;
  id: string;
  axes: number;
}

export interface InputState {
  /** The correction now, in [-1, 1] of the device range. */
  value: number;
  source: InputSource;
  /** The chosen gamepad's raw axes at the last poll (for the calibration screen), or []. */
  rawAxes: number[];
  /** The raw value of the chosen axis, or null without a gamepad. */
  raw: number | null;
  /** The chosen gamepad's buttons held at the last poll, or []. */
  buttons: boolean[];
  gamepads: GamepadInfo[];
}

let settings: InputSettings = DEFAULT_SETTINGS;
let lastPoll = 0;
let keyDir: -1 | 0 | 1 = 0;
let keyValue = 0;
const keysDown = new Set<string>();
let pointer: { startX: number; halfWidth: number; x: number } | null = null;

export const inputState: InputState = {
  value: 0,
  source: "none",
  rawAxes: [],
  raw: null,
  buttons: [],
  gamepads: [],
};

export function setInputSettings(next: InputSettings): void {
  settings = next;
}

export function getInputSettings(): InputSettings {
  return settings;
}

function readGamepads(): (Gamepad | null)[] {
  if (typeof navigator === "undefined" || typeof navigator.getGamepads !== "function") return [];
  try {
    return Array.from(navigator.getGamepads());
  } catch {
    return []; // e.g. a permissions policy that forbids gamepads
  }
}

/** The chosen device: by id, else the first connected gamepad. */
function chosen(pads: (Gamepad | null)[]): Gamepad | null {
  const connected = pads.filter((p): p is Gamepad => !!p && p.connected !== false);
  return connected.find((p) => p.id === settings.deviceId) ?? connected[0] ?? null;
}

/** One poll: call once per animation frame with its timestamp (ms). */
export function pollInput(now: number): InputState {
  const dt = lastPoll ? Math.min(0.1, Math.max(0, (now - lastPoll) / 1000)) : 0;
  lastPoll = now;

  const pads = readGamepads();
  const pad = chosen(pads);
  inputState.gamepads = pads
    .filter((p): p is Gamepad => !!p)
    .map((p) => ({ index: p.index, id: p.id, axes: p.axes.length }));
  inputState.rawAxes = pad ? Array.from(pad.axes) : [];
  inputState.buttons = pad ? Array.from(pad.buttons ?? [], (b) => !!b?.pressed) : [];
  const raw = pad ? pad.axes[settings.axis] : undefined;
  inputState.raw = typeof raw === "number" ? raw : null;

  keyValue = rampKeyboard(keyValue, keyDir, dt, settings.keyRampPerS);

  if (pointer) {
    inputState.value = dragToCorrection(pointer.x - pointer.startX, pointer.halfWidth);
    inputState.source = "pointer";
  } else if (keyDir !== 0) {
    inputState.value = keyValue;
    inputState.source = "keyboard";
  } else if (inputState.raw !== null) {
    inputState.value = mapAxis(inputState.raw, settings);
    inputState.source = "gamepad";
  } else {
    inputState.value = 0;
    inputState.source = "none";
  }
  return inputState;
}

/** Arrow keys steer; returns whether the key was one of them (so the caller can preventDefault). */
export function keyDown(key: string): boolean {
  if (key !== "ArrowLeft" && key !== "ArrowRight") return false;
  keysDown.add(key);
  keyDir = key === "ArrowLeft" ? -1 : 1;
  return true;
}

export function keyUp(key: string): boolean {
  if (key !== "ArrowLeft" && key !== "ArrowRight") return false;
  keysDown.delete(key);
  // Still holding the other arrow: steer that way; none held: back to 0 at once.
  keyDir = keysDown.has("ArrowLeft") ? -1 : keysDown.has("ArrowRight") ? 1 : 0;
  if (keyDir === 0) keyValue = 0;
  return true;
}

/** Releases everything (window blur: a key released elsewhere never sends keyup here). */
export function releaseAll(): void {
  keysDown.clear();
  keyDir = 0;
  keyValue = 0;
  pointer = null;
}

export function pointerStart(x: number, halfWidth: number): void {
  pointer = { startX: x, halfWidth, x };
}

export function pointerMove(x: number): void {
  if (pointer) pointer.x = x;
}

export function pointerEnd(): void {
  pointer = null;
}
