import { describe, expect, it } from "vitest";
import { FORMAT_OPTIONS, type FormFields, importView, uploadOptions } from "./importOptions";
import { uploadForm } from "./api";

const typed: FormFields = { name: " n ", thetaMax: "25", units: "degrees", flip: true, fps: "10", annotator: " amy " };

describe("import options per format", () => {
  it("sends nothing but the name for the core format (drive.json records the rest)", () => {
    const o = uploadOptions("backseat", typed, []);
    expect(o).toMatchObject({ name: "n", thetaMaxDeg: null, steeringUnits: null, steeringSign: 1, fps: 0, annotator: "" });
    const form = uploadForm(o);
    expect(form.has("theta_max_deg") || form.has("steering_units") || form.has("annotator")).toBe(false);
    expect(form.get("steering_sign")).toBe("1");
    expect(form.get("fps")).toBe("0");
  });

  it("sends what the authors' CSV honours, not units or fps", () => {
    expect(uploadOptions("authors", typed, [])).toMatchObject({
      thetaMaxDeg: 25,
      steeringUnits: null,
      steeringSign: -1,
      fps: 0,
      annotator: "amy",
    });
  });

  it.each(["udacity", "donkey", "video"] as const)("sends θ max, units, sign and fps for %s, no annotator", (format) => {
    expect(uploadOptions(format, typed, [])).toMatchObject({
      thetaMaxDeg: 25,
      steeringUnits: "degrees",
      steeringSign: -1,
      fps: 10,
      annotator: "",
    });
    expect(FORMAT_OPTIONS[format].notes.fps).toBeTruthy();
  });

  it("sends blank fields as the server's defaults", () => {
    const blank: FormFields = { name: "", thetaMax: " ", units: "", flip: false, fps: "", annotator: "" };
    expect(uploadOptions("udacity", blank, [])).toMatchObject({ thetaMaxDeg: null, steeringUnits: null, steeringSign: 1, fps: 0 });
  });
});

describe("importView", () => {
  it("names the new stages and shows their fraction", () => {
    expect(importView({ stage: "chunks", done: 45, total: 90 })).toEqual({
      stage: "chunks",
      fraction: 0.5,
      text: "Packing frames for replay: 45 of 90",
    });
    expect(importView({ stage: "telemetry", done: 0, total: 0 }).fraction).toBeNull();
    expect(importView({ stage: "frames", done: 1, total: 4 }).text).toBe("Checking frames: 1 of 4");
  });
});
