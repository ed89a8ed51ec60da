import { useEffect, useState } from "preact/hooks";
import { errorMessage } from "../../api/errors";
import { jobsApi } from "../../api/jobs";
import type { components } from "../../api/schema";
import { type Evaluation, EvaluateFields, GridFields, Presets } from "./JobFormParts";
import { TrainField } from "./TrainField";
import {
  type FieldSpec,
  type Grid,
  gridSize,
  HIDDEN,
  initialValues,
  list,
  MAIN,
  type Options,
  presetState,
  toConfig,
  type Values,
} from "./trainingForm";

type TrainConfig = components["schemas"]["TrainJobConfig"];
type Dataset = components["schemas"]["DatasetPublic"];
type Track = components["schemas"]["EvalSpec"]["track"];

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
  const [evaluation, setEvaluation] = useState<Evaluation>({
    track: "paper-like",
    trials: "8",
    maxSeconds: "",
  });
  const [grid, setGrid] = useState<Grid>({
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
    const next = presetState(opts, presetName, base);
    if (!next) return;
    setValues(next.values);
    setMaxFrames(next.maxFrames);
    setEvaluation((old) => ({ ...old, trials: next.trials, maxSeconds: next.maxSeconds }));
    setPreset(presetName);
  };

  useEffect(() => {
    void jobsApi.trainingOptions().then(({ data, error }) => {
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

  const input = (f: FieldSpec, extra?: { placeholder?: string; disabled?: boolean }) => (
    <TrainField
      key={f.name}
      field={f}
      value={values[f.name]}
      onChange={(v) => set(f.name, v)}
      placeholder={extra?.placeholder}
      disabled={extra?.disabled}
    />
  );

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
        track: evaluation.track as Track, // one of options.tracks, which the server lists
        trials: Number(evaluation.trials),
        max_seconds: evaluation.maxSeconds ? Number(evaluation.maxSeconds) : null,
        video: true,
        video_trials: 1, // one video: encoding every trial made evaluations 3-6x slower
        seed: 0,
      },
    ];
    if (grid.on) {
      const { data, error } = await jobsApi.createGrid({
        name,
        base: config,
        axes: { seed: list(grid.seeds), alpha: list(grid.alphas), lr: list(grid.lrs) },
        evaluate,
        max_jobs: 200,
      });
      setBusy(false);
      if (data) onQueued((data.jobs ?? []).map((j) => j.id));
      else setFailure(errorMessage(error, "The grid could not be queued."));
      return;
    }
    const { data, error } = await jobsApi.create({ name, config, evaluate });
    setBusy(false);
    if (data) onQueued([data.id]);
    else setFailure(errorMessage(error, "The job could not be queued."));
  };

  const nJobs = gridSize(grid);

  return (
    <form class="card" onSubmit={submit} aria-label="Queue training">
      <h2>Train a policy</h2>
      <Presets presets={options.presets} chosen={preset} onChoose={(name) => applyPreset(options, name)} />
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
      <EvaluateFields
        tracks={options.tracks}
        value={evaluation}
        onChange={(next) => setEvaluation((old) => ({ ...old, ...next }))}
      />
      <GridFields grid={grid} onChange={setGrid} />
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
