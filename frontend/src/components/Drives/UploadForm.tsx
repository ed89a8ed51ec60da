import { useRef, useState } from "preact/hooks";
import { FORMATS, type DriveFormat, type DrivePublic, type ProgressView, progressView, sendingView } from "../../lib/drives/upload";
import { uploadDrive } from "./api";
import { FORMAT_OPTIONS, type ImportOption, type Units, accepts, importView, uploadOptions } from "./importOptions";

const HINTS: Record<DriveFormat, string> = {
  backseat: "A zip of a drive folder: drive.json, telemetry.csv and frames/000000.jpg…",
  udacity: "driving_log.csv (7 columns, no header) with its IMG/ folder, zipped; steering in [-1, 1] by default.",
  authors: "The authors' 15-column CSV: telemetry-only; its correction column becomes an annotator's labels.",
  donkey: "A zipped Donkeycar tub v2: manifest.json and catalogs (deleted_indexes are skipped).",
  video: "Two files: the video and a CSV with one telemetry row per frame.",
};

/** Upload a drive to a project (admins), with the import's progress streamed back. */
export function UploadForm({ projectId, onUploaded }: { projectId: number; onUploaded: (d: DrivePublic) => void }) {
  const [format, setFormat] = useState<DriveFormat>("backseat");
  const [name, setName] = useState("");
  const [thetaMax, setThetaMax] = useState("");
  const [units, setUnits] = useState<Units>("");
  const [flip, setFlip] = useState(false);
  const [fps, setFps] = useState("");
  const [annotator, setAnnotator] = useState("");
  const [files, setFiles] = useState<File[]>([]);
  const [busy, setBusy] = useState(false);
  const [view, setView] = useState<ProgressView | null>(null);
  const [error, setError] = useState<string | null>(null);
  const fileInput = useRef<HTMLInputElement>(null);
  const abort = useRef<AbortController | null>(null);
  const meta = FORMATS.find((f) => f.value === format) ?? FORMATS[0];
  // Only the options this format honours are offered (and sent): the server refuses the others.
  const options = FORMAT_OPTIONS[format];
  const offers = (o: ImportOption) => accepts(format, o);

  const submit = async (e: Event) => {
    e.preventDefault();
    if (!files.length) return setError("Choose the drive's file first.");
    setBusy(true);
    setError(null);
    setView(sendingView(0, null));
    const ctl = new AbortController();
    abort.current = ctl;
    try {
      const drive = await uploadDrive(
        projectId,
        uploadOptions(format, { name, thetaMax, units, flip, fps, annotator }, files),
        (loaded, total) => setView(sendingView(loaded, total)),
        (line) => setView(importView(line)),
        ctl.signal,
      );
      setView(progressView({ stage: "done", done: 1, total: 1, drive }));
      setFiles([]);
      setName("");
      if (fileInput.current) fileInput.current.value = "";
      onUploaded(drive);
    } catch (exc) {
      setView(null);
      setError(exc instanceof Error ? exc.message : String(exc));
    } finally {
      abort.current = null;
      setBusy(false);
    }
  };

  const pct = view?.fraction === null || view?.fraction === undefined ? null : Math.round(view.fraction * 100);

  return (
    <form class="card upload" aria-label="Upload a drive" onSubmit={submit}>
      <h2>Upload a drive</h2>
      <fieldset class="upload__grid" disabled={busy}>
        <div class="field upload__wide">
          <label class="field">
            Format
            <select aria-label="Format" aria-describedby="upload-format-hint" value={format} onChange={(e) => setFormat((e.currentTarget as HTMLSelectElement).value as DriveFormat)}>
              {FORMATS.map((f) => (
                <option key={f.value} value={f.value}>
                  {f.label}
                </option>
              ))}
            </select>
          </label>
          <span id="upload-format-hint" class="upload__hint">
            {HINTS[format]}
          </span>
        </div>
        <label class="field">
          Drive name
          <input value={name} maxLength={200} placeholder="from the file" onInput={(e) => setName((e.currentTarget as HTMLInputElement).value)} />
        </label>
        <label class="field">
          θ max (degrees)
          <input type="number" min="0.1" max="90" step="any" disabled={!offers("thetaMaxDeg")} value={offers("thetaMaxDeg") ? thetaMax : ""} placeholder={options.fixed.thetaMaxDeg ?? "server default"} onInput={(e) => setThetaMax((e.currentTarget as HTMLInputElement).value)} />
        </label>
        <label class="field">
          Steering units
          <select aria-label="Steering units" disabled={!offers("steeringUnits")} value={offers("steeringUnits") ? units : ""} onChange={(e) => setUnits((e.currentTarget as HTMLSelectElement).value as Units)}>
            <option value="">{options.fixed.steeringUnits ?? "format default (normalized, [-1, 1])"}</option>
            <option value="normalized">normalized [-1, 1]</option>
            <option value="degrees">degrees</option>
            <option value="radians">radians</option>
          </select>
        </label>
        <label class="field">
          Frame rate (fps)
          <input type="number" min="0" step="any" disabled={!offers("fps")} value={offers("fps") ? fps : ""} placeholder={options.fixed.fps ?? "from the source"} aria-describedby={options.notes.fps ? "upload-fps-hint" : undefined} onInput={(e) => setFps((e.currentTarget as HTMLInputElement).value)} />
          {options.notes.fps && (
            <span id="upload-fps-hint" class="upload__hint">
              {options.notes.fps}
            </span>
          )}
        </label>
        {offers("annotator") && (
          <label class="field">
            Annotator of the correction column
            <input value={annotator} maxLength={64} placeholder="authors-<file name>" onInput={(e) => setAnnotator((e.currentTarget as HTMLInputElement).value)} />
          </label>
        )}
        <label class="field field--check upload__wide" title={options.fixed.steeringSign}>
          <input type="checkbox" disabled={!offers("steeringSign")} checked={offers("steeringSign") && flip} onChange={(e) => setFlip((e.currentTarget as HTMLInputElement).checked)} />
          Positive steering means left in this source (flip the sign)
          {options.fixed.steeringSign && <span class="upload__hint"> ({options.fixed.steeringSign})</span>}
        </label>
        <label class="field upload__wide">
          {meta.multiple ? "Drive files (video and CSV)" : "Drive file"}
          <input
            ref={fileInput}
            type="file"
            accept={meta.accept}
            multiple={meta.multiple}
            onChange={(e) => setFiles(Array.from((e.currentTarget as HTMLInputElement).files ?? []))}
          />
        </label>
      </fieldset>
      <div class="upload__actions">
        <button type="submit" class="button" disabled={busy || !files.length}>
          {busy ? "Uploading…" : "Upload"}
        </button>
        {busy && (
          <button type="button" class="button button--quiet" onClick={() => abort.current?.abort()}>
            Cancel
          </button>
        )}
      </div>
      {view && (
        <div class={`upload__progress upload__progress--${view.stage}`}>
          <progress aria-label="Import progress" max={100} value={pct ?? undefined} />
          <p role="status" aria-label="Import status">
            {view.text}
            {pct !== null && view.stage !== "done" ? ` (${pct}%)` : ""}
          </p>
        </div>
      )}
      {error && (
        <p role="alert" class="error-box" aria-label="Import error">
          {error}
        </p>
      )}
    </form>
  );
}
