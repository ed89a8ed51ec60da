import { describe, expect, it } from "vitest";
import {
  importErrorText,
  NdjsonSplitter,
  parseHeaders,
  progressView,
  readProgress,
  sendingView,
  xhrFetch,
  type ImportProgress,
} from "./upload";

const drive = {
  id: 7,
  project_id: 1,
  name: "swerve",
  theta_max_deg: 50,
  fps: 20,
  n_frames: 80,
  duration_s: 3.95,
  has_images: true,
  source_format: "backseat",
  created_at: "2024-01-01T00:00:00Z",
  deleted_at: null,
  meta: {},
  round: 0,
};

function streamOf(parts: string[]): ReadableStream<Uint8Array> {
  const enc = new TextEncoder();
  return new ReadableStream({
    start(c) {
      for (const p of parts) c.enqueue(enc.encode(p));
      c.close();
    },
  });
}

describe("NdjsonSplitter", () => {
  it("parses lines cut anywhere and keeps the partial one", () => {
    const s = new NdjsonSplitter<{ a: number }>();
    expect(s.push('{"a":1}\n{"a"')).toEqual([{ a: 1 }]);
    expect(s.push(":2}\n\n{")).toEqual([{ a: 2 }]);
    expect(s.push('"a":3}')).toEqual([]);
    expect(s.end()).toEqual([{ a: 3 }]);
    expect(s.end()).toEqual([]);
  });
});

describe("readProgress", () => {
  it("reports every line and resolves with the last, split across chunks and UTF-8 bytes", async () => {
    const lines: ImportProgress[] = [
      { stage: "frames", done: 50, total: 80 },
      { stage: "frames", done: 80, total: 80 },
      { stage: "done", done: 1, total: 1, drive: { ...drive, name: "Straße" } },
    ];
    const text = lines.map((l) => JSON.stringify(l)).join("\n") + "\n";
    const bytes = new TextEncoder().encode(text);
    const ß = text.indexOf("ß");
    const cut = new TextEncoder().encode(text.slice(0, ß)).length + 1; // inside the two-byte ß
    const body = new ReadableStream<Uint8Array>({
      start(c) {
        c.enqueue(bytes.slice(0, 10));
        c.enqueue(bytes.slice(10, cut));
        c.enqueue(bytes.slice(cut));
        c.close();
      },
    });
    const seen: ImportProgress[] = [];
    const last = await readProgress(body, (p) => seen.push(p));
    expect(seen).toEqual(lines);
    expect(last?.drive?.name).toBe("Straße");
  });

  it("takes a last line without a newline", async () => {
    const last = await readProgress(
      streamOf(['{"stage":"error","done":0,"total":0,"error":{"code":"invalid_drive","message":"x"}}']),
      () => {},
    );
    expect(last?.stage).toBe("error");
  });
});

describe("progressView", () => {
  it("gives the stage's fraction, indeterminate without a total", () => {
    expect(progressView({ stage: "frames", done: 20, total: 80 })).toEqual({
      stage: "frames",
      fraction: 0.25,
      text: "Checking frames: 20 of 80",
    });
    expect(progressView({ stage: "unpack", done: 0, total: 0 })).toEqual({
      stage: "unpack",
      fraction: null,
      text: "Unpacking…",
    });
    expect(progressView({ stage: "rows", done: 9, total: 4 }).fraction).toBe(1);
  });

  it("names the drive when done and the error's location when failed", () => {
    expect(progressView({ stage: "done", done: 1, total: 1, drive }).text).toBe(
      "Imported “swerve”: 80 frames, 4.0 s",
    );
    const message = "driving_log.csv, row 3, field 'steering': 'abc' is not a number";
    const v = progressView({
      stage: "error",
      done: 0,
      total: 0,
      error: { code: "invalid_drive", message, details: [{ field: "driving_log.csv:3:steering", message }] },
    });
    expect(v).toEqual({ stage: "error", fraction: null, text: message });
  });

  it("bytes sent", () => {
    expect(sendingView(512 * 1024, 2 * 1024 * 1024)).toEqual({
      stage: "sending",
      fraction: 0.25,
      text: "Uploading 512 KB of 2.0 MB",
    });
    expect(sendingView(10, null).fraction).toBeNull();
  });
});

describe("importErrorText", () => {
  it("reads the API error body, a 422's field list, strings and Errors", () => {
    expect(importErrorText({ error: { code: "forbidden", message: "admins only", details: [] } })).toBe(
      "admins only",
    );
    expect(
      importErrorText({
        error: {
          code: "validation_error",
          message: "invalid form",
          details: [{ field: "body.theta_max_deg", message: "must be > 0" }],
        },
      }),
    ).toBe("invalid form; body.theta_max_deg: must be > 0");
    expect(importErrorText("HTTP 502")).toBe("HTTP 502");
    expect(importErrorText(new TypeError("offline"))).toBe("offline");
    expect(importErrorText(null)).toBe("The import failed.");
  });
});

describe("parseHeaders", () => {
  it("splits getAllResponseHeaders()", () => {
    const h = parseHeaders("content-type: application/x-ndjson\r\nx-a: 1: 2\r\n");
    expect(h.get("Content-Type")).toBe("application/x-ndjson");
    expect(h.get("x-a")).toBe("1: 2");
  });
});

class FakeXhr {
  upload = { onprogress: null as ((e: ProgressEvent) => void) | null };
  onreadystatechange: (() => void) | null = null;
  onprogress: (() => void) | null = null;
  onload: (() => void) | null = null;
  onerror: (() => void) | null = null;
  onabort: (() => void) | null = null;
  readyState = 0;
  status = 0;
  statusText = "";
  responseText = "";
  opened: [string, string] | null = null;
  headers: Record<string, string> = {};
  body: unknown = null;
  open(method: string, url: string) {
    this.opened = [method, url];
    this.readyState = 1;
  }
  setRequestHeader(k: string, v: string) {
    this.headers[k] = v;
  }
  send(body: unknown) {
    this.body = body;
  }
  abort() {
    this.onabort?.();
  }
  getAllResponseHeaders() {
    return "content-type: application/x-ndjson\r\ncontent-length: 999\r\n";
  }
}

describe("xhrFetch", () => {
  it("sends the form with the request's headers but its own multipart type, and streams the answer", async () => {
    const xhr = new FakeXhr();
    const form = new FormData();
    form.append("format", "backseat");
    const sent: [number, number | null][] = [];
    const request = new Request("http://x/api/projects/1/drives?stream=true", {
      method: "POST",
      body: form,
      headers: { "X-CSRF-Token": "tok" },
    });
    const pending = xhrFetch(
      form,
      (l, t) => sent.push([l, t]),
      () => xhr as never,
    )(request);
    expect(xhr.opened).toEqual(["POST", "http://x/api/projects/1/drives?stream=true"]);
    expect(xhr.headers["x-csrf-token"]).toBe("tok");
    expect(Object.keys(xhr.headers).map((k) => k.toLowerCase())).not.toContain("content-type");
    expect(xhr.body).toBe(form);
    xhr.upload.onprogress?.({ loaded: 5, total: 10, lengthComputable: true } as ProgressEvent);
    xhr.readyState = 2;
    xhr.status = 200;
    xhr.onreadystatechange?.();
    const response = await pending;
    expect(response.status).toBe(200);
    expect(response.headers.get("content-length")).toBeNull();
    xhr.readyState = 3;
    xhr.responseText = '{"stage":"frames","done":1,"total":2}\n{"sta';
    xhr.onprogress?.();
    xhr.readyState = 4;
    xhr.responseText += 'ge":"done","done":1,"total":1}\n';
    xhr.onload?.();
    const seen: string[] = [];
    await readProgress(response.body as ReadableStream<Uint8Array>, (p) => seen.push(p.stage));
    expect(seen).toEqual(["frames", "done"]);
    expect(sent).toEqual([[5, 10]]);
  });

  it("rejects like fetch when the server cannot be reached", async () => {
    const xhr = new FakeXhr();
    const pending = xhrFetch(
      new FormData(),
      () => {},
      () => xhr as never,
    )(new Request("http://x/", { method: "POST" }));
    xhr.readyState = 4;
    xhr.onreadystatechange?.();
    xhr.onerror?.();
    await expect(pending).rejects.toThrow(/cannot be reached/);
  });
});
