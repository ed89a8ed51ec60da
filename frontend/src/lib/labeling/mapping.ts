// From a raw input value to a correction, as pure functions so the rule is
// testable and the same for gamepad, keyboard and pointer.
//
// A correction is a number in [-1, 1] of the device's declared range:
// +1 = "steer `rangeDeg` degrees more to the right" (θ > 0 is steering right),
// 0 = "the driver is doing fine". Degrees are `c * rangeDeg`.

export interface Calibration {
  /** Raw axis value at full left, at rest and at full right (measured on the calibration screen). */
  min: number;
  center: number;
  max: number;
}

export interface InputSettings {
  /** `Gamepad.id` of the chosen device; null = the first connected gamepad. */
  deviceId: string | null;
  /** Index into `Gamepad.axes`. */
  axis: number;
  invert: boolean;
  /** Fraction of the half-range around the centre that reads as 0, in [0, 0.9]. */
  deadZone: number;
  /** Multiplier after the dead zone; the result is clamped to [-1, 1]. */
  gain: number;
  calibration: Calibration;
  /** Degrees that a full correction (1.0) stands for: the device's declared range (a gamepad stick: 22°). */
  rangeDeg: number;
  /** How fast a held arrow key ramps the correction, in full range per second. */
  keyRampPerS: number;
  /** Drive-along: stick deflection (fraction of full) past which the person takes the wheel. */
  takeoverThreshold: number;
  /** Drive-along: seconds the person keeps the wheel after letting go, before the model steers again. */
  takeoverHoldS: number;
  /** Drive-along: the gamepad button (standard mapping index) held to take the wheel; Shift on the keyboard. */
  takeoverButton: number;
}

export const DEFAULT_SETTINGS: InputSettings = {
  deviceId: null,
  axis: 0,
  invert: false,
  deadZone: 0.05,
  gain: 1,
  calibration: { min: -1, center: 0, max: 1 },
  rangeDeg: 22,
  keyRampPerS: 2,
  // the server's defaults (backseat.sim.drive_along.TakeoverSettings); the saved values come from it
  takeoverThreshold: 0.3,
  takeoverHoldS: 0.5,
  takeoverButton: 5,
};

export function clamp(x: number, lo = -1, hi = 1): number {
  return Math.min(hi, Math.max(lo, x));
}

/** Raw axis value → [-1, 1] with the calibration's centre at 0 and each end at ±1 (piecewise linear). */
export function calibrate(raw: number, { min, center, max }: Calibration): number {
  if (!Number.isFinite(raw)) return 0;
  const d = raw - center;
  const span = d >= 0 ? max - center : center - min;
  if (!(span > 1e-6)) return 0;
  return clamp(d / span);
}

/** Zero inside the dead zone, then rescaled so the output still reaches ±1 without a jump. */
export function applyDeadZone(x: number, deadZone: number): number {
  const dz = clamp(deadZone, 0, 0.9);
  const a = Math.abs(x);
  if (a <= dz) return 0;
  return (Math.sign(x) * (a - dz)) / (1 - dz);
}

export function applyGain(x: number, gain: number): number {
  return clamp(x * (Number.isFinite(gain) ? gain : 1));
}

/** The whole mapping: calibrate, dead zone, invert, gain, clamp. */
export function mapAxis(
  raw: number,
  s: Pick<InputSettings, "calibration" | "deadZone" | "invert" | "gain">,
): number {
  let x = applyDeadZone(calibrate(raw, s.calibration), s.deadZone);
  if (s.invert) x = -x;
  const out = applyGain(x, s.gain);
  return out === 0 ? 0 : out; // no -0 in stored samples
}

export function toDegrees(c: number, rangeDeg: number): number {
  return c * rangeDeg;
}

/**
 * Keyboard fallback: while an arrow key is held the correction ramps toward
 * that side at `rampPerS` (full range per second); on release it returns to 0
 * at once, like a self-centring stick let go.
 */
export function rampKeyboard(value: number, direction: -1 | 0 | 1, dtS: number, rampPerS: number): number {
  if (direction === 0) return 0;
  // Pressing the other way starts from the centre, not from the far side.
  const start = Math.sign(value) === -direction ? 0 : value;
  return clamp(start + direction * rampPerS * Math.max(0, dtS));
}

/** Pointer dragging on the wheel: horizontal offset from the grab point over half the wheel's width. */
export function dragToCorrection(dxPx: number, halfWidthPx: number): number {
  if (!(halfWidthPx > 0)) return 0;
  return clamp(dxPx / halfWidthPx);
}

/** Settings from the server (or anything else), with every missing or invalid field defaulted. */
export function normalizeSettings(value: unknown): InputSettings {
  const v = (value && typeof value === "object" ? value : {}) as Record<string, unknown>;
  const num = (x: unknown, d: number, lo: number, hi: number) =>
    typeof x === "number" && Number.isFinite(x) ? clamp(x, lo, hi) : d;
  const cal = (v.calibration && typeof v.calibration === "object" ? v.calibration : {}) as Record<
    string,
    unknown
  >;
  const calibration = {
    min: num(cal.min, DEFAULT_SETTINGS.calibration.min, -1, 1),
    center: num(cal.center, DEFAULT_SETTINGS.calibration.center, -1, 1),
    max: num(cal.max, DEFAULT_SETTINGS.calibration.max, -1, 1),
  };
  if (!(calibration.min < calibration.center && calibration.center < calibration.max)) {
    calibration.min = -1;
    calibration.center = 0;
    calibration.max = 1;
  }
  return {
    deviceId: typeof v.deviceId === "string" && v.deviceId ? v.deviceId : null,
    axis: Math.round(num(v.axis, DEFAULT_SETTINGS.axis, 0, 15)),
    invert: typeof v.invert === "boolean" ? v.invert : DEFAULT_SETTINGS.invert,
    deadZone: num(v.deadZone, DEFAULT_SETTINGS.deadZone, 0, 0.9),
    gain: num(v.gain, DEFAULT_SETTINGS.gain, 0.1, 10),
    calibration,
    rangeDeg: num(v.rangeDeg, DEFAULT_SETTINGS.rangeDeg, 1, 90),
    keyRampPerS: num(v.keyRampPerS, DEFAULT_SETTINGS.keyRampPerS, 0.1, 20),
    takeoverThreshold: num(v.takeoverThreshold, DEFAULT_SETTINGS.takeoverThreshold, 0.01, 0.99),
    takeoverHoldS: num(v.takeoverHoldS, DEFAULT_SETTINGS.takeoverHoldS, 0, 5),
    takeoverButton: Math.round(num(v.takeoverButton, DEFAULT_SETTINGS.takeoverButton, 0, 31)),
  };
}
