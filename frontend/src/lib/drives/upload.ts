// Drive upload: the NDJSON progress stream of POST /api/projects/{pid}/drives?stream=true
// (backend DriveImportProgress), and a fetch adapter over XMLHttpRequest so the upload's
// bytes can be counted. The adapter is handed to the shared typed client (`api.POST(...,
// { fetch })`), so the CSRF header and the 401 handling stay in src/api/middleware.ts.

import type { components } from "../../api/schema";

export type DrivePublic = components["schemas"]["DrivePublic"];

/** One NDJSON line (backend/schemas/drives.py DriveImportProgress). */
export interface ImportProgress {
  stage: string;
  done: number;
  total: number;
  drive?: DrivePublic | null;
  error?: { code: string; message: string; details?: Record<string, unknown>[] } | null;
}

/** What the page shows: the stage, its fraction (null = indeterminate), a sentence. */
export interface ProgressView {
  stage: string;
  fraction: number | null;
  text: string;
}

const STAGE_NAMES: Record<string, string> = {
  sending: "Uploading",
  unpack: "Unpacking",
  frames: "Checking frames",
  telemetry: "Reading telemetry",
  upload: "Storing",
  rows: "Writing rows",
  done: "Done",
  error: "Failed",
};

export function stageName(stage: string): string {
  return STAGE_NAMES[stage] ?? stage.charAt(0).toUpperCase() + stage.slice(1);
}

/** Splits a text stream into NDJSON values; lines may arrive cut anywhere. */
export class NdjsonSplitter<T = unknown> {
  private rest = "";

  /** The complete lines in `text` (after what came before), parsed; keeps a partial last line. */
  push(text: string): T[] {
    this.rest += text;
    const lines = this.rest.split("\n");
    this.rest = lines.pop() ?? "";
    return lines.filter((l) => l.trim()).map((l) => JSON.parse(l) as T);
  }

  /** The last line when the stream ended without a newline. */
  end(): T[] {
    const last = this.rest.trim();
    this.rest = "";
    return last ? [JSON.parse(last) as T] : [];
  }
}

function bytes(n: number): string {
  if (n < 1024) return `${n} B`;
  if (n < 1024 ** 2) return `${(n / 1024).toFixed(0)} KB`;
  if (n < 1024 ** 3) return `${(n / 1024 ** 2).toFixed(1)} MB`;
  return `${(n / 1024 ** 3).toFixed(2)} GB`;
}

/** The bytes-sent phase, before the server answers. */
export function sendingView(loaded: number, total: number | null): ProgressView {
  const fraction = total ? Math.min(1, loaded / total) : null;
  const text = total ? `Uploading ${bytes(loaded)} of ${bytes(total)}` : `Uploading ${bytes(loaded)}`;
  return { stage: "sending", fraction, text };
}

/** A server progress line as the page shows it. */
export function progressView(p: ImportProgress): ProgressView {
  if (p.stage === "error") return { stage: "error", fraction: null, text: importErrorText(p.error) };
  if (p.stage === "done") {
    const d = p.drive;
    return {
      stage: "done",
      fraction: 1,
      text: d ? `Imported “${d.name}”: ${d.n_frames} frames, ${d.duration_s.toFixed(1)} s` : "Imported",
    };
  }
  const fraction = p.total > 0 ? Math.min(1, Math.max(0, p.done / p.total)) : null;
  const text = p.total > 0 ? `${stageName(p.stage)}: ${p.done} of ${p.total}` : `${stageName(p.stage)}…`;
  return { stage: p.stage, fraction, text };
}

/**
 * The error's message, which names the file, row and field ("driving_log.csv, row 3, field
 * 'steering': …"); for a form validation error (422 from FastAPI) its fields.
 */
export function importErrorText(error: unknown): string {
  if (error && typeof error === "object") {
    const e = ("error" in error ? (error as { error: unknown }).error : error) as {
      message?: unknown;
      details?: unknown;
    } | null;
    if (e && typeof e === "object") {
      const message = typeof e.message === "string" ? e.message : "";
      const details = Array.isArray(e.details) ? e.details : [];
      const extra = details
        .map((d) => {
          const field = d && typeof d === "object" ? (d as { field?: unknown }).field : undefined;
          const msg = d && typeof d === "object" ? (d as { message?: unknown }).message : undefined;
          return typeof msg === "string" && !message.includes(msg)
            ? typeof field === "string"
              ? `${field}: ${msg}`
              : msg
            : "";
        })
        .filter(Boolean);
      const all = [message, ...extra].filter(Boolean).join("; ");
      if (all) return all;
    }
  }
  if (typeof error === "string" && error) return error;
  if (error instanceof Error && error.message) return error.message;
  return "The import failed.";
}

/** Reads the NDJSON body line by line; resolves with the last line (done or error). */
export async function readProgress(
  body: ReadableStream<Uint8Array>,
  onLine: (p: ImportProgress) => void,
): Promise<ImportProgress | null> {
  const reader = body.getReader();
  const decoder = new TextDecoder();
  const split = new NdjsonSplitter<ImportProgress>();
  let last: ImportProgress | null = null;
  const each = (items: ImportProgress[]) => {
    for (const p of items) {
      last = p;
      onLine(p);
    }
  };
  for (;;) {
    const { done, value } = await reader.read();
    if (done) break;
    each(split.push(decoder.decode(value, { stream: true })));
  }
  each(split.push(decoder.decode()));
  each(split.end());
  return last;
}

/** The headers of XMLHttpRequest.getAllResponseHeaders(). */
export function parseHeaders(raw: string): Headers {
  const h = new Headers();
  for (const line of raw.trim().split(/[\r\n]+/)) {
    const i = line.indexOf(":");
    if (i > 0) h.append(line.slice(0, i).trim(), line.slice(i + 1).trim());
  }
  return h;
}

type XhrLike = Pick<
  XMLHttpRequest,
  | "open"
  | "send"
  | "abort"
  | "setRequestHeader"
  | "getAllResponseHeaders"
  | "readyState"
  | "status"
  | "statusText"
  | "responseText"
> & {
  upload: { onprogress: ((e: ProgressEvent) => void) | null };
  onreadystatechange: (() => void) | null;
  onprogress: (() => void) | null;
  onload: (() => void) | null;
  onerror: (() => void) | null;
  onabort: (() => void) | null;
};

/**
 * A `fetch` for openapi-fetch's per-request `fetch` option that sends `form` with
 * XMLHttpRequest (fetch cannot report upload progress) and streams the answer as it arrives.
 * Method, URL and headers (the middleware's CSRF header among them) come from the Request;
 * the body is `form` itself, not the Request's copy, so a file is never read into memory
 * (and the browser writes the multipart boundary).
 */
export function xhrFetch(
  form: FormData,
  onUpload: (loaded: number, total: number | null) => void,
  makeXhr: () => XhrLike = () => new XMLHttpRequest() as unknown as XhrLike,
): (request: Request) => Promise<Response> {
  return (request) =>
    new Promise<Response>((resolve, reject) => {
      const xhr = makeXhr();
      xhr.open(request.method, request.url);
      request.headers.forEach((value, key) => {
        if (key.toLowerCase() !== "content-type") xhr.setRequestHeader(key, value);
      });
      const encoder = new TextEncoder();
      let sent = 0;
      let control: ReadableStreamDefaultController<Uint8Array> | null = null;
      let answered = false;
      const pump = () => {
        const text = xhr.responseText ?? "";
        if (control && text.length > sent) {
          control.enqueue(encoder.encode(text.slice(sent)));
          sent = text.length;
        }
      };
      const answer = () => {
        // status 0 is a network error: onerror reports it.
        if (answered || xhr.readyState < 2 || xhr.status === 0) return;
        answered = true;
        const body = new ReadableStream<Uint8Array>({
          start(c) {
            control = c;
          },
        });
        const headers = parseHeaders(xhr.getAllResponseHeaders());
        // A streamed body has no length yet; openapi-fetch must not take it for empty.
        headers.delete("content-length");
        resolve(new Response(body, { status: xhr.status, statusText: xhr.statusText, headers }));
      };
      const fail = (why: string) => {
        if (!answered) reject(new TypeError(why));
        else control?.error(new TypeError(why));
      };
      xhr.upload.onprogress = (e) => onUpload(e.loaded, e.lengthComputable ? e.total : null);
      xhr.onreadystatechange = () => {
        answer();
        pump();
      };
      xhr.onprogress = () => {
        answer();
        pump();
      };
      xhr.onload = () => {
        answer();
        pump();
        control?.close();
      };
      xhr.onerror = () => fail("The upload failed: the server cannot be reached.");
      xhr.onabort = () => fail("The upload was cancelled.");
      request.signal?.addEventListener("abort", () => xhr.abort());
      xhr.send(form);
    });
}
