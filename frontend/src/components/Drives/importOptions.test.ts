import { describe, expect, it } from "vitest";
// What GET /api/drive-formats serves, committed for tests (tests/backend/test_drive_formats.py
// fails when it differs from the server's registry).
import served from "./driveFormats.sample.json";
import { type DriveFormats, importView, offers, optionHint, uploadOptions } from "./importOptions";
import { uploadForm } from "./api";

const registry = served as unknown as DriveFormats;
const typed = {
  theta_max_deg: "25",
  steering_units: "degrees",
  steering_sign: true,
  fps: "10",
  annotator: " amy ",
  telemetry_only: true,
  resize_frames: true,
  model_id: "7",
  round: "1",
};
const fmt = (name: string) => {
  const f = registry.items.find((x) => x.name === name);
  if (!f) throw new Error(name);
  return f;
};

describe("import options from the served registry", () => {
  it("sends only what each format honours, never a refused option", () => {
    for (const f of registry.items) {
      const o = uploadOptions(f, registry.options, " n ", typed, []);
      expect(o.format).toBe(f.name);
      expect(o.name).toBe("n");
      for (const k of Object.keys(o.values)) expect(f.refuses[k]).toBeUndefined();
      for (const opt of registry.options)
        if (!(opt.name in f.refuses)) expect(o.values[opt.name]).toBeDefined();
    }
  });

  it("sends nothing but the name, resize_frames and the round tag for the core format (drive.json records the rest; the project's camera and the model that drove it are not in it)", () => {
    const form = uploadForm(uploadOptions(fmt("backseat"), registry.options, "n", typed, []));
    expect([...form.keys()].sort()).toEqual(["format", "model_id", "name", "resize_frames", "round"]);
  });

  it("sends the values as the server's form fields", () => {
    const o = uploadOptions(fmt("udacity"), registry.options, "", typed, []);
    expect(o.values).toMatchObject({
      theta_max_deg: "25",
      steering_units: "degrees",
      steering_sign: "-1",
      fps: "10",
      telemetry_only: "true",
    });
    expect(uploadOptions(fmt("authors"), registry.options, "", typed, []).values.annotator).toBe("amy");
  });

  it("leaves blank fields and unticked boxes to the server's defaults", () => {
    const blank = {
      theta_max_deg: " ",
      steering_units: "",
      steering_sign: false,
      fps: "",
      annotator: "",
      telemetry_only: false,
    };
    expect(uploadOptions(fmt("udacity"), registry.options, "", blank, []).values).toEqual({});
  });

  it("says why a refused option is disabled and when an honoured one applies", () => {
    const fps = registry.options.find((o) => o.name === "fps");
    if (!fps) throw new Error("fps");
    expect(offers(fmt("backseat"), fps)).toBe(false);
    expect(optionHint(fmt("backseat"), fps)).toContain("telemetry.csv");
    expect(offers(fmt("donkey"), fps)).toBe(true);
    expect(optionHint(fmt("donkey"), fps)).toContain("_timestamp_ms");
  });

  it("keeps a file's relative path in the form", () => {
    const f = new File(["x"], "a.jpg");
    Object.defineProperty(f, "webkitRelativePath", { value: "drive/IMG/a.jpg" });
    const form = uploadForm({ format: "udacity", name: "", values: {}, files: [f] });
    expect((form.get("file") as File).name).toBe("drive/IMG/a.jpg");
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
