// The upload form's options, built from the format registry the server serves
// (GET /api/drive-formats: backseat/formats). Nothing here lists formats or options: a
// format's refused options are disabled (the server would answer 422) and say why.
import type { components, paths } from "../../api/schema";
import { type ImportProgress, type ProgressView, progressView } from "../../lib/drives/upload";
import type { UploadOptions } from "./api";

export type DriveFormats = components["schemas"]["DriveFormatsPublic"];
export type DriveFormatInfo = components["schemas"]["DriveFormatPublic"];
export type ImportOptionInfo = components["schemas"]["ImportOptionPublic"];
/** What the user typed or ticked, by option name. */
export type OptionValues = Record<string, string | boolean>;

/** Whether `format` honours `option` (else the form disables it and shows why). */
export function offers(format: DriveFormatInfo, option: ImportOptionInfo): boolean {
  return !(option.name in format.refuses);
}

/** The hint under an option: why the format refuses it, or when it applies. */
export function optionHint(format: DriveFormatInfo, option: ImportOptionInfo): string | undefined {
  return format.refuses[option.name] ?? format.notes[option.name];
}

/** The form value sent for an option, or null when it is neutral (the server's default). */
export function formValue(option: ImportOptionInfo, value: string | boolean | undefined): string | null {
  if (option.kind === "sign")
    return value === true ? String((option.choices ?? [1, -1]).find((c) => c !== option.default)) : null;
  if (option.kind === "flag") return value === true ? "true" : null;
  const v = typeof value === "string" ? value.trim() : "";
  return v === "" ? null : v;
}

/** The upload's options: what the user gave for the options the format honours; nothing for the rest. */
export function uploadOptions(
  format: DriveFormatInfo,
  options: readonly ImportOptionInfo[],
  name: string,
  values: OptionValues,
  files: File[],
): UploadOptions {
  const sent: Record<string, string> = {};
  for (const o of options) {
    if (!offers(format, o)) continue;
    const v = formValue(o, values[o.name]);
    if (v !== null) sent[o.name] = v;
  }
  return { format: format.name, name: name.trim(), values: sent, files };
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

/** One NDJSON line as the OpenAPI document describes it (generated from backend/schemas/drives.py). */
export type ProgressLine =
  paths["/api/projects/{project_id}/drives"]["post"]["responses"][200]["content"]["application/x-ndjson"];

// The hand-written ImportProgress must accept every line the server documents.
const _lineFits = (line: ProgressLine): ImportProgress => line;
void _lineFits;
