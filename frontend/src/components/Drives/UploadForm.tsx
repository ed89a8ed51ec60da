import { useEffect, useRef, useState } from "preact/hooks";
import { type DrivePublic, type ProgressView, progressView, sendingView } from "../../lib/drives/upload";
import { listFormats, uploadDrive } from "./api";
import {
  type DriveFormatInfo,
  type DriveFormats,
  type ImportOptionInfo,
  type OptionValues,
  importView,
  offers,
  optionHint,
  uploadOptions,
} from "./importOptions";

/** One import option's input, as its declaration says (number, choice, sign, text, flag). */
function OptionField({
  format,
  option,
  value,
  onChange,
}: {
  format: DriveFormatInfo;
  option: ImportOptionInfo;
  value: string | boolean | undefined;
  onChange: (v: string | boolean) => void;
}) {
  const on = offers(format, option);
  const hint = optionHint(format, option);
  const hintId = `upload-hint-${option.name}`;
  const described = hint ? hintId : undefined;
  const text = on && typeof value === "string" ? value : "";
  const ticked = on && value === true;
  const hintLine = hint && (
    <span id={hintId} class="upload__hint">
      {hint}
    </span>
  );
  if (option.kind === "sign" || option.kind === "flag") {
    return (
      <label class="field field--check upload__wide" title={hint}>
        <input
          type="checkbox"
          disabled={!on}
          checked={ticked}
          aria-describedby={described}
          onChange={(e) => onChange((e.currentTarget as HTMLInputElement).checked)}
        />
        {option.label}
        {hintLine}
      </label>
    );
  }
  if (option.kind === "choice") {
    return (
      <label class="field">
        {option.label}
        <select
          aria-label={option.label}
          disabled={!on}
          value={text}
          aria-describedby={described}
          onChange={(e) => onChange((e.currentTarget as HTMLSelectElement).value)}
        >
          <option value="">the format's default</option>
          {(option.choices ?? []).map((c) => (
            <option key={String(c)} value={String(c)}>
              {String(c)}
            </option>
          ))}
        </select>
        {hintLine}
      </label>
    );
  }
  const number = option.kind === "number";
  return (
    <label class="field">
      {option.label}
      <input
        type={number ? "number" : "text"}
        min={number ? (option.minimum ?? option.exclusive_minimum ?? undefined) : undefined}
        max={number ? (option.maximum ?? undefined) : undefined}
        step={number ? "any" : undefined}
        maxLength={option.max_length ?? undefined}
        disabled={!on}
        value={text}
        placeholder={on ? "default" : "not used by this format"}
        aria-describedby={described}
        onInput={(e) => onChange((e.currentTarget as HTMLInputElement).value)}
      />
      {hintLine}
    </label>
  );
}

/** Upload a drive to a project (admins), with the import's progress streamed back. */
export function UploadForm({
  projectId,
  onUploaded,
}: {
  projectId: number;
  onUploaded: (d: DrivePublic) => void;
}) {
  const [registry, setRegistry] = useState<DriveFormats | null>(null);
  const [formatName, setFormatName] = useState("");
  const [name, setName] = useState("");
  const [values, setValues] = useState<OptionValues>({});
  const [files, setFiles] = useState<File[]>([]);
  const [busy, setBusy] = useState(false);
  const [view, setView] = useState<ProgressView | null>(null);
  const [error, setError] = useState<string | null>(null);
  const fileInput = useRef<HTMLInputElement>(null);
  const abort = useRef<AbortController | null>(null);

  useEffect(() => {
    listFormats()
      .then((r) => {
        setRegistry(r);
        setFormatName((f) => f || r.items[0]?.name || "");
      })
      .catch((exc) => setError(exc instanceof Error ? exc.message : String(exc)));
  }, []);

  const format = registry?.items.find((f) => f.name === formatName) ?? registry?.items[0];

  const submit = async (e: Event) => {
    e.preventDefault();
    if (!format || !registry) return;
    if (!files.length) return setError("Choose the drive's file first.");
    setBusy(true);
    setError(null);
    setView(sendingView(0, null));
    const ctl = new AbortController();
    abort.current = ctl;
    try {
      const drive = await uploadDrive(
        projectId,
        uploadOptions(format, registry.options, name, values, files),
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

  const pct =
    view?.fraction === null || view?.fraction === undefined ? null : Math.round(view.fraction * 100);

  return (
    <form class="card upload" aria-label="Upload a drive" onSubmit={submit}>
      <h2>Upload a drive</h2>
      <fieldset class="upload__grid" disabled={busy || !format}>
        <div class="field upload__wide">
          <label class="field">
            Format
            <select
              aria-label="Format"
              aria-describedby="upload-format-hint"
              value={format?.name ?? ""}
              onChange={(e) => setFormatName((e.currentTarget as HTMLSelectElement).value)}
            >
              {(registry?.items ?? []).map((f) => (
                <option key={f.name} value={f.name}>
                  {f.label}
                </option>
              ))}
            </select>
          </label>
          <span id="upload-format-hint" class="upload__hint">
            {format?.description ?? "Loading the formats…"}
          </span>
        </div>
        <label class="field">
          Drive name
          <input
            value={name}
            maxLength={200}
            placeholder="from the file"
            onInput={(e) => setName((e.currentTarget as HTMLInputElement).value)}
          />
        </label>
        {format &&
          registry?.options.map((o) => (
            <OptionField
              key={o.name}
              format={format}
              option={o}
              value={values[o.name]}
              onChange={(v) => setValues((old) => ({ ...old, [o.name]: v }))}
            />
          ))}
        <label class="field upload__wide">
          {format?.multiple ? "Drive files" : "Drive file"}
          <input
            ref={fileInput}
            type="file"
            accept={format?.accept.join(",")}
            multiple={format?.multiple ?? false}
            onChange={(e) => setFiles(Array.from((e.currentTarget as HTMLInputElement).files ?? []))}
          />
        </label>
      </fieldset>
      <div class="upload__actions">
        <button type="submit" class="button" disabled={busy || !files.length || !format}>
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
