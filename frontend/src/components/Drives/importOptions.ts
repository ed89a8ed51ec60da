// Which import options each drive format honours (the server refuses the others with a 422
// naming the field: backend/importers REFUSED_OPTIONS), and the progress line as the upload
// form shows it.
import type { paths } from "../../api/schema";
import { type DriveFormat, type ImportProgress, type ProgressView, progressView } from "../../lib/drives/upload";
import type { UploadOptions } from "./api";

export type ImportOption = "thetaMaxDeg" | "steeringUnits" | "steeringSign" | "fps" | "annotator";
export type Units = "" | "normalized" | "degrees" | "radians";

export interface FormatOptions {
  /** The options the form offers for this format; the others are disabled and not sent. */
  accepts: readonly ImportOption[];
  /** When an offered option only applies to some sources of the format. */
  notes: Partial<Record<ImportOption, string>>;
  /** Where the value of an option not offered comes from (the disabled field says so). */
  fixed: Partial<Record<ImportOption, string>>;
}

export const FORMAT_OPTIONS: Record<DriveFormat, FormatOptions> = {
  backseat: {
    accepts: [],
    notes: {},
    fixed: {
      thetaMaxDeg: "from drive.json",
      steeringUnits: "from drive.json (normalized)",
      steeringSign: "drive.json's convention: positive steers right",
      fps: "from telemetry.csv",
      annotator: "from labels/<annotator>.csv",
    },
  },
  udacity: {
    accepts: ["thetaMaxDeg", "steeringUnits", "steeringSign", "fps"],
    notes: { fps: "Only for image names without timestamps (center_YYYY_MM_DD_HH_MM_SS_mmm.jpg)." },
    fixed: { annotator: "a 7-column log has no labels; choose the authors' format for 15 columns" },
  },
  authors: {
    accepts: ["thetaMaxDeg", "steeringSign", "annotator"],
    notes: {},
    fixed: { steeringUnits: "the CSV's own (normalized; corrections in degrees)", fps: "from the image names" },
  },
  donkey: {
    accepts: ["thetaMaxDeg", "steeringUnits", "steeringSign", "fps"],
    notes: { fps: "Only for records without _timestamp_ms." },
    fixed: { annotator: "a tub has no labels" },
  },
  video: {
    accepts: ["thetaMaxDeg", "steeringUnits", "steeringSign", "fps"],
    notes: { fps: "Only for a CSV without a t column (default: the video's own frame rate)." },
    fixed: { annotator: "a video has no labels" },
  },
};

export function accepts(format: DriveFormat, option: ImportOption): boolean {
  return FORMAT_OPTIONS[format].accepts.includes(option);
}

/** The form's fields as typed. */
export interface FormFields {
  name: string;
  thetaMax: string;
  units: Units;
  flip: boolean;
  fps: string;
  annotator: string;
}

/** The upload's options: what the user typed for the options the format honours, neutral values for the rest. */
export function uploadOptions(format: DriveFormat, f: FormFields, files: File[]): UploadOptions {
  const has = (o: ImportOption) => accepts(format, o);
  return {
    format,
    name: f.name.trim(),
    thetaMaxDeg: has("thetaMaxDeg") && f.thetaMax.trim() ? Number(f.thetaMax) : null,
    steeringUnits: has("steeringUnits") ? f.units || null : null,
    steeringSign: has("steeringSign") && f.flip ? -1 : 1,
    fps: has("fps") && f.fps.trim() ? Number(f.fps) : 0,
    annotator: has("annotator") ? f.annotator.trim() : "",
    files,
  };
}

const EXTRA_STAGES: Record<string, string> = {
  chunks: "Packing frames for replay",
  labels: "Importing labels",
};

/** A server progress line as the form shows it (stage and percentage). */
export function importView(p: ImportProgress): ProgressView {
  const view = progressView(p);
  const name = EXTRA_STAGES[p.stage];
  if (!name) return view;
  return { ...view, text: p.total > 0 ? `${name}: ${p.done} of ${p.total}` : `${name}…` };
}

/** One NDJSON line as the OpenAPI document describes it (generated from backend/schemas.py). */
export type ProgressLine =
  paths["/api/projects/{project_id}/drives"]["post"]["responses"][200]["content"]["application/x-ndjson"];

// The hand-written ImportProgress must accept every line the server documents.
const _lineFits = (line: ProgressLine): ImportProgress => line;
void _lineFits;
