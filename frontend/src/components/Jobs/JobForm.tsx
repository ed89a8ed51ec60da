import { useEffect, useState } from "preact/hooks";
import { api } from "../../api/client";
import { errorMessage } from "../../api/errors";
import type { components } from "../../api/schema";

type TrainConfig = components["schemas"]["TrainJobConfig"];
type Dataset = components["schemas"]["DatasetPublic"];
type Options = components["schemas"]["TrainingOptionsPublic"];
type FieldSpec = components["schemas"]["TrainingFieldPublic"];
type Track = components["schemas"]["EvalSpec"]["track"];

/** Config fields with their own place in the form; the rest are the loss's hyperparameters or
 * "More settings", all built from what GET /api/training-options serves. */
const MAIN = ["loss", "net", "lr", "epochs", "batch_size", "alpha", "threshold", "seed"] as const;
const HIDDEN = new Set(["device", "fnet_angles_deg"]);
const LABELS: Record<string, string> = {
  loss: "Loss",
  net: "Network",
  lr: "Learning rate",
  epochs: "Epochs",
  batch_size: "Batch size",
  alpha: "α (negatives)",
  threshold: "Threshold f to its sign",
  seed: "Seed",
};
const label = (name: string) => LABELS[name] ?? name.replace(/_/g, " ");

type Values = Record<string, string | boolean>;

function initialValues(fields: FieldSpec[]): Values {
  const out: Values = {};
  for (const f of fields) {
    if (f.kind === "boolean") out[f.name] = Boolean(f.default);
    else if (f.kind !== "list")
      out[f.name] = f.default === null || f.default === undefined ? "" : String(f.default);
  }
  return out;
}

/** The form's values as the request's config: numbers parsed, empty optional fields null,
 * empty required ones left out (the server's default). */
function toConfig(fields: FieldSpec[], values: Values): Record<string, unknown> {
  const out: Record<string, unknown> = {};
  for (const f of fields) {
    if (!(f.name in values) || HIDDEN.has(f.name)) continue;
    const v = values[f.name];
    if (f.kind === "boolean") out[f.name] = Boolean(v);
    else if (v === "") {
      if (f.optional) out[f.name] = null;
    } else out[f.name] = f.kind === "number" || f.kind === "integer" ? Number(v) : v;
  }
  return out;
}

const list = (s: string) =>
  s
    .split(",")
    .map((x) => x.trim())
    .filter(Boolean)
    .map(Number);

/** Queue a training job (evaluated when it finishes) or a grid of them. */
export function JobForm({
  datasets,
  initialSnapshot,
  onQueued,
  denied = null,
}: {
  datasets: Dataset[];
  initialSnapshot: number | null;
  onQueued: (jobIds: number[]) => void;
  /** Why the user may not queue jobs here (lib/roles.ts), shown beside the disabled button. */
  denied?: string | null;
}) {
  const ready = datasets.filter((d) => d.status === "ready");
  const [options, setOptions] = useState<Options | null>(null);
  const [loadError, setLoadError] = useState<string | null>(null);
  const [snapshot, setSnapshot] = useState<number | null>(initialSnapshot);
  const [preset, setPreset] = useState<string | null>(null);
  const [values, setValues] = useState<Values>({});
  const [maxFrames, setMaxFrames] = useState("");
  const [track, setTrack] = useState("paper-like");
  const [trials, setTrials] = useState("8");
  const [maxSeconds, setMaxSeconds] = useState("");
  const [grid, setGrid] = useState({
    on: false,
    seeds: "0, 1, 2",
    alphas: "0, 1",
    lrs: "0.0003, 0.001, 0.003",
  });
  const [name, setName] = useState("");
  const [busy, setBusy] = useState(false);
  const [failure, setFailure] = useState<string | null>(null);
  const snap = snapshot ?? ready[ready.length - 1]?.id ?? null;

  const applyPreset = (opts: Options, presetName: string, base?: Values) => {
    const p = opts.presets.find((x) => x.name === presetName);
    if (!p) return;
    const next: Values = { ...(base ?? initialValues(opts.fields)) };
    for (const [k, v] of Object.entries(p.config)) {
      if (k === "max_frames") continue;
      next[k] = typeof v === "boolean" ? v : v === null ? "" : String(v);
    }
    setValues(next);
    setMaxFrames(p.config["max_frames"] !== undefined ? String(p.config["max_frames"]) : "");
    setTrials(String(p.evaluate["trials"] ?? 8));
    setMaxSeconds(p.evaluate["max_seconds"] ? String(p.evaluate["max_seconds"]) : "");
    setPreset(presetName);
  };

  useEffect(() => {
    void api.GET("/api/training-options").then(({ data, error }) => {
      if (!data) {
        setLoadError(errorMessage(error, "The training options could not be loaded."));
        return;
      }
      setOptions(data);
      const first = data.presets.find((p) => p.default) ?? data.presets[0];
      if (first) applyPreset(data, first.name, initialValues(data.fields));
      else setValues(initialValues(data.fields));
    });
  }, []);

  if (loadError)
    return (
      <section class="card" aria-label="Queue training">
        <h2>Train a policy</h2>
        <p role="alert" class="error">
          {loadError}
        </p>
      </section>
    );
  if (!options)
    return (
      <section class="card" aria-label="Queue training">
        <h2>Train a policy</h2>
        <p class="muted">Loading the training options…</p>
      </section>
    );

  const fields = options.fields;
  const byName = Object.fromEntries(fields.map((f) => [f.name, f]));
  const loss = options.losses.find((l) => l.name === values["loss"]);
  const net = options.nets.find((n) => n.name === values["net"]);
  const allHyper = new Set(options.losses.flatMap((l) => l.hyperparams));
  const lossFields = (loss?.hyperparams ?? [])
    .map((n) => byName[n])
    .filter((f): f is FieldSpec => !!f && f.kind !== "list");
  const more = fields.filter(
    (f) => !(MAIN as readonly string[]).includes(f.name) && !allHyper.has(f.name) && !HIDDEN.has(f.name),
  );

  const set = (key: string, value: string | boolean) => {
    setValues((old) => ({ ...old, [key]: value }));
    setPreset(null);
  };

  const input = (f: FieldSpec, extra?: { placeholder?: string; disabled?: boolean }) => {
    if (f.kind === "boolean")
      return (
        <label class="field field--check" key={f.name} title={f.description}>
          <input
            type="checkbox"
            checked={Boolean(values[f.name])}
            onChange={(e) => set(f.name, (e.target as HTMLInputElement).checked)}
          />
          {label(f.name)}
        </label>
      );
    const numeric = f.kind === "number" || f.kind === "integer";
    const id = `train-${f.name}`;
    return (
      <div class="field" key={f.name}>
        <label for={id}>{label(f.name)}</label>
        <input
          id={id}
          type={numeric ? "number" : "text"}
          step={f.kind === "integer" ? "1" : "any"}
          min={f.minimum ?? f.exclusive_minimum ?? undefined}
          max={f.maximum ?? undefined}
          value={String(values[f.name] ?? "")}
          placeholder={extra?.placeholder ?? (f.optional ? "none" : "")}
          disabled={extra?.disabled}
          aria-describedby={`${id}-help`}
          onInput={(e) => set(f.name, (e.target as HTMLInputElement).value)}
        />
        <small id={`${id}-help`} class="muted">
          {f.description}
        </small>
      </div>
    );
  };

  const submit = async (e: Event) => {
    e.preventDefault();
    if (!snap || denied) return;
    setBusy(true);
    setFailure(null);
    const config = {
      ...toConfig(fields, values),
      snapshot_id: snap,
      max_frames: maxFrames ? Number(maxFrames) : null,
    } as TrainConfig;
    const evaluate = [
      {
        // what fits the snapshot's drives: the simulator for its own drives, offline and
        // replay on the held-out frames for drives from a car (the track applies to the first)
        simulator: "auto" as const,
        split: "validation" as const,
        track: track as Track, // one of options.tracks, which the server lists
        trials: Number(trials),
        max_seconds: maxSeconds ? Number(maxSeconds) : null,
        video: true,
        video_trials: 1, // one video: encoding every trial made evaluations 3-6x slower
        seed: 0,
      },
    ];
    if (grid.on) {
      const { data, error } = await api.POST("/api/grids", {
        body: {
          name,
          base: config,
          axes: { seed: list(grid.seeds), alpha: list(grid.alphas), lr: list(grid.lrs) },
          evaluate,
          max_jobs: 200,
        },
      });
      setBusy(false);
      if (data) onQueued((data.jobs ?? []).map((j) => j.id));
      else setFailure(errorMessage(error, "The grid could not be queued."));
      return;
    }
    const { data, error } = await api.POST("/api/jobs", { body: { name, config, evaluate } });
    setBusy(false);
    if (data) onQueued([data.id]);
    else setFailure(errorMessage(error, "The job could not be queued."));
  };

  const nJobs = grid.on
    ? Math.max(1, list(grid.seeds).length) *
      Math.max(1, list(grid.alphas).length) *
      Math.max(1, list(grid.lrs).length)
    : 1;
  const chosen = options.presets.find((p) => p.name === preset);

  return (
    <form class="card" onSubmit={submit} aria-label="Queue training">
      <h2>Train a policy</h2>
      <div class="presets" role="group" aria-label="Presets" style={{ margin: "0.6rem 0" }}>
        {options.presets.map((p) => (
          <button
            key={p.name}
            type="button"
            class="preset"
            aria-pressed={preset === p.name}
            onClick={() => applyPreset(options, p.name)}
          >
            {p.title}
            <small>{p.note}</small>
          </button>
        ))}
      </div>
      <p class="muted" aria-live="polite">
        {chosen
          ? `${chosen.title}: ${chosen.duration} on the Demo project with 2 CPU cores.`
          : "Custom settings."}
      </p>
      <div class="form-grid">
        <label class="field" style={{ gridColumn: "span 2" }}>
          Dataset snapshot
          <select
            value={snap ?? ""}
            required
            onChange={(e) => setSnapshot(Number((e.target as HTMLSelectElement).value))}
          >
            {!ready.length && <option value="">no ready snapshot</option>}
            {ready.map((d) => (
              <option key={d.id} value={d.id}>
                {d.name} ({d.n_frames} frames)
              </option>
            ))}
          </select>
        </label>
        <label class="field" style={{ gridColumn: "span 2" }}>
          Job name
          <input
            value={name}
            placeholder="automatic"
            maxLength={200}
            onInput={(e) => setName((e.target as HTMLInputElement).value)}
          />
        </label>
        <div class="field">
          <label for="train-loss">Loss</label>
          <select
            id="train-loss"
            aria-describedby="train-loss-help"
            value={String(values["loss"])}
            onChange={(e) => set("loss", (e.target as HTMLSelectElement).value)}
          >
            {options.losses.map((l) => (
              <option key={l.name} value={l.name}>
                {l.name}
              </option>
            ))}
          </select>
          <small id="train-loss-help" class="muted">
            {loss?.summary}
          </small>
        </div>
        <label class="field" title={byName["net"]?.description}>
          Network
          <select
            value={String(values["net"])}
            onChange={(e) => set("net", (e.target as HTMLSelectElement).value)}
          >
            {options.nets.map((n) => (
              <option key={n.name} value={n.name}>
                {n.name}
              </option>
            ))}
          </select>
        </label>
        {byName["lr"] &&
          input(byName["lr"], { placeholder: net ? `${net.default_lr} (${net.name}'s default)` : "" })}
        {(["epochs", "batch_size", "alpha", "seed"] as const).map(
          (n) => byName[n] && input(byName[n], n === "seed" ? { disabled: grid.on } : undefined),
        )}
        <label class="field">
          Max frames
          <input
            type="number"
            min="10"
            value={maxFrames}
            placeholder="all"
            onInput={(e) => {
              setMaxFrames((e.target as HTMLInputElement).value);
              setPreset(null);
            }}
          />
        </label>
        {byName["threshold"] && input(byName["threshold"])}
        {lossFields.map((f) => input(f))}
      </div>
      <details class="fieldset">
        <summary>More settings (early stopping, clipping, …)</summary>
        <div class="form-grid">{more.map((f) => input(f))}</div>
      </details>
      <fieldset class="fieldset">
        <legend>Evaluate when done</legend>
        <div class="form-grid">
          <label class="field">
            Track
            <select value={track} onChange={(e) => setTrack((e.target as HTMLSelectElement).value)}>
              {options.tracks.map((t) => (
                <option key={t}>{t}</option>
              ))}
            </select>
          </label>
          <label class="field">
            Trials
            <input
              type="number"
              min="1"
              max="100"
              value={trials}
              onInput={(e) => setTrials((e.target as HTMLInputElement).value)}
            />
          </label>
          <label class="field">
            Max seconds per trial
            <input
              type="number"
              min="1"
              value={maxSeconds}
              placeholder="no cap"
              onInput={(e) => setMaxSeconds((e.target as HTMLInputElement).value)}
            />
          </label>
        </div>
      </fieldset>
      <fieldset class="fieldset">
        <legend>
          <label class="field field--check">
            <input
              type="checkbox"
              checked={grid.on}
              onChange={(e) => setGrid({ ...grid, on: (e.target as HTMLInputElement).checked })}
            />
            Grid (every combination)
          </label>
        </legend>
        {grid.on && (
          <div class="form-grid">
            <label class="field">
              Seeds
              <input
                value={grid.seeds}
                onInput={(e) => setGrid({ ...grid, seeds: (e.target as HTMLInputElement).value })}
              />
            </label>
            <label class="field">
              α values
              <input
                value={grid.alphas}
                onInput={(e) => setGrid({ ...grid, alphas: (e.target as HTMLInputElement).value })}
              />
            </label>
            <label class="field">
              Learning rates
              <input
                value={grid.lrs}
                onInput={(e) => setGrid({ ...grid, lrs: (e.target as HTMLInputElement).value })}
              />
            </label>
          </div>
        )}
      </fieldset>
      <div class="form-actions">
        <button
          type="submit"
          class="button"
          disabled={busy || !snap || !!denied}
          aria-describedby={denied ? "queue-denied" : undefined}
        >
          {busy ? "Queueing…" : grid.on ? `Queue grid (${nJobs} jobs)` : "Queue job"}
        </button>
        {denied && (
          <p id="queue-denied" class="muted" role="note">
            {denied}
          </p>
        )}
        {failure && (
          <p role="alert" class="error">
            {failure}
          </p>
        )}
      </div>
    </form>
  );
}
