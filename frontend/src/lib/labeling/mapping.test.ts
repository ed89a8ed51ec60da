import { describe, expect, it } from "vitest";
import {
  applyDeadZone,
  applyGain,
  calibrate,
  DEFAULT_SETTINGS,
  dragToCorrection,
  mapAxis,
  normalizeSettings,
  rampKeyboard,
  toDegrees,
} from "./mapping";

const settings = { ...DEFAULT_SETTINGS, deadZone: 0 };

describe("calibrate", () => {
  it("maps the measured centre to 0 and each measured end to ±1, piecewise", () => {
    const cal = { min: -0.8, center: 0.1, max: 0.6 };
    expect(calibrate(0.1, cal)).toBe(0);
    expect(calibrate(0.6, cal)).toBe(1);
    expect(calibrate(-0.8, cal)).toBe(-1);
    expect(calibrate(0.35, cal)).toBeCloseTo(0.5);
    expect(calibrate(-0.35, cal)).toBeCloseTo(-0.5);
    expect(calibrate(1, cal)).toBe(1); // past the measured end: clamped
  });
  it("reads a degenerate calibration or a NaN axis as centred", () => {
    expect(calibrate(0.5, { min: 0, center: 0, max: 0 })).toBe(0);
    expect(calibrate(Number.NaN, DEFAULT_SETTINGS.calibration)).toBe(0);
  });
});

describe("dead zone", () => {
  it("is 0 inside and continuous at its edge, still reaching ±1", () => {
    expect(applyDeadZone(0.1, 0.1)).toBe(0);
    expect(applyDeadZone(-0.05, 0.1)).toBe(0);
    expect(applyDeadZone(0.1001, 0.1)).toBeCloseTo(0, 3);
    expect(applyDeadZone(1, 0.1)).toBe(1);
    expect(applyDeadZone(-1, 0.1)).toBe(-1);
    expect(applyDeadZone(0.55, 0.1)).toBeCloseTo(0.5);
  });
  it("is the identity at 0", () => {
    for (const x of [-1, -0.3, 0, 0.2, 1]) expect(applyDeadZone(x, 0)).toBe(x);
  });
});

describe("gain", () => {
  it("scales and clamps to the device range", () => {
    expect(applyGain(0.3, 2)).toBeCloseTo(0.6);
    expect(applyGain(0.8, 2)).toBe(1);
    expect(applyGain(-0.8, 2)).toBe(-1);
    expect(applyGain(0.5, 0.5)).toBe(0.25);
  });
});

describe("mapAxis", () => {
  it("applies calibration, dead zone, invert and gain in that order", () => {
    const s = { ...settings, deadZone: 0.2, gain: 1.5, invert: true };
    // 0.6 → dead zone: (0.6-0.2)/0.8 = 0.5 → invert −0.5 → gain −0.75
    expect(mapAxis(0.6, s)).toBeCloseTo(-0.75);
    expect(mapAxis(0.1, s)).toBe(0);
    expect(Object.is(mapAxis(0.1, s), -0)).toBe(false);
  });
  it("is odd and monotonic for a symmetric calibration", () => {
    const s = { ...settings, deadZone: 0.1, gain: 1.3 };
    let last = -Infinity;
    for (let raw = -1; raw <= 1.0001; raw += 0.05) {
      const v = mapAxis(raw, s);
      expect(v).toBeGreaterThanOrEqual(last);
      expect(mapAxis(-raw, s)).toBeCloseTo(-v, 12);
      last = v;
    }
  });
  it("gives degrees by the declared device range", () => {
    expect(toDegrees(mapAxis(0.5, settings), 22)).toBeCloseTo(11);
  });
});

describe("keyboard ramp", () => {
  it("ramps while held, saturates, and returns to 0 on release", () => {
    let v = 0;
    for (let i = 0; i < 10; i++) v = rampKeyboard(v, 1, 0.05, 2);
    expect(v).toBeCloseTo(1);
    v = rampKeyboard(v, 1, 0.05, 2);
    expect(v).toBe(1);
    expect(rampKeyboard(v, 0, 0.016, 2)).toBe(0);
  });
  it("starts from the centre when switching sides", () => {
    expect(rampKeyboard(0.8, -1, 0.1, 2)).toBeCloseTo(-0.2);
  });
});

describe("drag", () => {
  it("maps the horizontal offset over half the wheel to [-1, 1]", () => {
    expect(dragToCorrection(50, 100)).toBe(0.5);
    expect(dragToCorrection(-300, 100)).toBe(-1);
    expect(dragToCorrection(10, 0)).toBe(0);
  });
});

describe("normalizeSettings", () => {
  it("defaults what is missing and clamps what is out of range", () => {
    expect(normalizeSettings(null)).toEqual(DEFAULT_SETTINGS);
    const s = normalizeSettings({
      axis: 2,
      deadZone: 5,
      gain: "x",
      invert: true,
      calibration: { min: 1, center: 0, max: -1 },
    });
    expect(s.axis).toBe(2);
    expect(s.deadZone).toBe(0.9);
    expect(s.gain).toBe(1);
    expect(s.invert).toBe(true);
    expect(s.calibration).toEqual({ min: -1, center: 0, max: 1 });
  });
});
