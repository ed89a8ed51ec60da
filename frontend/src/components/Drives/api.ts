// The drive page's server calls, over the drives client (src/api/drives.ts).
import { drivesApi } from "../../api/drives";
import { errorMessage } from "../../api/errors";
import {
  type DrivePublic,
  type ImportProgress,
  importErrorText,
  readProgress,
  xhrFetch,
} from "../../lib/drives/upload";
import type { DriveFormats } from "./importOptions";

export interface UploadOptions {
  /** A format name the server serves (GET /api/drive-formats). */
  format: string;
  name: string;
  /** Form field -> value, only for the options given (neutral ones are left to the server). */
  values: Record<string, string>;
  files: File[];
}

export function uploadForm(o: UploadOptions): FormData {
  const form = new FormData();
  form.append("format", o.format);
  form.append("name", o.name);
  for (const [k, v] of Object.entries(o.values)) form.append(k, v);
  // a folder's files keep their relative paths (IMG/…): the server looks them up there
  for (const f of o.files) form.append("file", f, f.webkitRelativePath || f.name);
  return form;
}

/** The import formats and options (the server's registry). */
export async function listFormats(): Promise<DriveFormats> {
  const r = await drivesApi.formats();
  if (!r.data) throw new Error(errorMessage(r.error, `HTTP ${r.response.status}`));
  return r.data;
}

/**
 * Uploads a drive with ?stream=true: `onUpload` while the bytes go, `onLine` for each
 * server progress line. Resolves with the drive; throws an Error whose message names the
 * file, row and field when the import fails.
 */
export async function uploadDrive(
  projectId: number,
  o: UploadOptions,
  onUpload: (loaded: number, total: number | null) => void,
  onLine: (p: ImportProgress) => void,
  signal?: AbortSignal,
): Promise<DrivePublic> {
  const form = uploadForm(o);
  const r = await drivesApi.upload(projectId, form, xhrFetch(form, onUpload), signal);
  if (r.error !== undefined || !r.data)
    throw new Error(importErrorText(r.error ?? `HTTP ${r.response.status}`));
  const last = await readProgress(r.data as unknown as ReadableStream<Uint8Array>, onLine);
  if (last?.stage === "done" && last.drive) return last.drive;
  if (last?.stage === "error") throw new Error(importErrorText(last.error));
  throw new Error("The server ended the import without an answer; see the drive list.");
}

export async function listDrives(projectId: number, includeDeleted: boolean) {
  return drivesApi.list(projectId, { include_deleted: includeDeleted });
}

/** "soft" (restorable) or "hard" (had no labels: removed). */
export async function deleteDrive(driveId: number): Promise<"soft" | "hard"> {
  const r = await drivesApi.remove(driveId);
  if (!r.data) throw new Error(errorMessage(r.error, `HTTP ${r.response.status}`));
  return r.data.deleted;
}

export async function restoreDrive(driveId: number): Promise<DrivePublic> {
  const r = await drivesApi.restore(driveId);
  if (!r.data) throw new Error(errorMessage(r.error, `HTTP ${r.response.status}`));
  return r.data;
}
