import { useState } from "preact/hooks";
import { api } from "../../api/client";
import { errorMessage } from "../../api/errors";
import type { components } from "../../api/schema";

type TrainConfig = components["schemas"]["TrainJobConfig"];
type Dataset = components["schemas"]["DatasetPublic"];

interface Preset {
  id: string;
  title: string;
  note: string;
  values: Partial<Form>;
}

interface Form {
  loss: NonNullable<TrainConfig["loss"]>;
  alpha: string;
  threshold: boolean;
  lr: string;
  epochs: string;
  batch_size: string;
  max_frames: string;
  net: NonNullable<TrainConfig["net"]>;
  seed: string;
  track: string;
  trials: string;
  max_seconds: string;
  grid: boolean;
  seeds: string;
  alphas: string;
  lrs: string;
}

// The paper's best (scalar loss, negatives kept) and its baseline (threshold + alpha 0).
export const PRESETS: Preset[] = [
  {
    id: "reneg",
    title: "ReNeg scalar (paper)",
    note: "f·D², α = 1, lr 1e-5, 5 epochs, batch 100",
    values: { loss: "scalar", alpha: "1", threshold: false, lr: "0.00001", epochs: "5", batch_size: "100", trials: "8" },
  },
  {
    id: "bc",
    title: "Behavioral cloning",
    note: "threshold f, α = 0: only positive frames",
    values: { loss: "scalar", alpha: "0", threshold: true, lr: "0.00001", epochs: "5", batch_size: "100", trials: "8" },
  },
];

const INITIAL: Form = {
  loss: "scalar",
  alpha: "1",
  threshold: false,
  lr: "0.00001",
  epochs: "5",
  batch_size: "100",
  max_frames: "",
  net: "pilotnet",
  seed: "0",
  track: "paper-like",
  trials: "8",
  max_seconds: "",
  grid: false,
  seeds: "0, 1, 2",
  alphas: "0, 1",
  lrs: "0.000001, 0.00001",
};

const LOSSES: Form["loss"][] = ["scalar", "exponential", "inverse", "absolute", "weighted", "corrected", "fnet"];
const TRACKS = ["easy", "paper-like", "hard", "reneg-unity"];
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
}: {
  datasets: Dataset[];
  initialSnapshot: number | null;
  onQueued: (jobIds: number[]) => void;
}) {
  const ready = datasets.filter((d) => d.status === "ready");
  const [snapshot, setSnapshot] = useState<number | null>(initialSnapshot);
  const [preset, setPreset] = useState<string | null>("reneg");
  const [f, setF] = useState<Form>({ ...INITIAL, ...PRESETS[0]!.values });
  const [name, setName] = useState("");
  const [busy, setBusy] = useState(false);
  const [failure, setFailure] = useState<string | null>(null);
  const snap = snapshot ?? ready[ready.length - 1]?.id ?? null;

  const set = <K extends keyof Form>(key: K, value: Form[K]) => {
    setF((old) => ({ ...old, [key]: value }));
    setPreset(null);
  };
  const text = (key: keyof Form) => (e: Event) => set(key, (e.target as HTMLInputElement).value as never);

  const submit = async (e: Event) => {
    e.preventDefault();
    if (!snap) return;
    setBusy(true);
    setFailure(null);
    const config: TrainConfig = {
      snapshot_id: snap,
      loss: f.loss,
      alpha: Number(f.alpha),
      threshold: f.threshold,
      lr: Number(f.lr),
      epochs: Number(f.epochs),
      batch_size: Number(f.batch_size),
      net: f.net,
      seed: Number(f.seed),
      max_frames: f.max_frames ? Number(f.max_frames) : null,
      device: "auto",
      weight_decay: 0,
    };
    const evaluate = [
      {
        simulator: "lanefollow" as const,
        track: f.track,
        trials: Number(f.trials),
        max_seconds: f.max_seconds ? Number(f.max_seconds) : null,
        video: true,
        seed: 0,
      },
    ];
    if (f.grid) {
      const { data, error } = await api.POST("/api/grids", {
        body: { name, base: config, axes: { seed: list(f.seeds), alpha: list(f.alphas), lr: list(f.lrs) }, evaluate, max_jobs: 200 },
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

  const nJobs = f.grid ? Math.max(1, list(f.seeds).length) * Math.max(1, list(f.alphas).length) * Math.max(1, list(f.lrs).length) : 1;

  return (
    <form class="card" onSubmit={submit} aria-label="Queue training">
      <h2>Train a policy</h2>
      <div class="presets" role="group" aria-label="Presets" style={{ margin: "0.6rem 0" }}>
        {PRESETS.map((p) => (
          <button
            key={p.id}
            type="button"
            class="preset"
            aria-pressed={preset === p.id}
            onClick={() => {
              setF((old) => ({ ...old, ...p.values }));
              setPreset(p.id);
            }}
          >
            {p.title}
            <small>{p.note}</small>
          </button>
        ))}
      </div>
      <div class="form-grid">
        <label class="field" style={{ gridColumn: "span 2" }}>
          Dataset snapshot
          <select value={snap ?? ""} required onChange={(e) => setSnapshot(Number((e.target as HTMLSelectElement).value))}>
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
          <input value={name} placeholder="automatic" maxLength={200} onInput={(e) => setName((e.target as HTMLInputElement).value)} />
        </label>
        <label class="field">
          Loss
          <select value={f.loss} onChange={(e) => set("loss", (e.target as HTMLSelectElement).value as Form["loss"])}>
            {LOSSES.map((l) => (
              <option key={l}>{l}</option>
            ))}
          </select>
        </label>
        <label class="field">
          α (negatives)
          <input type="number" min="0" max="1" step="any" value={f.alpha} onInput={text("alpha")} />
        </label>
        <label class="field">
          Learning rate
          <input type="number" min="0" step="any" value={f.lr} onInput={text("lr")} />
        </label>
        <label class="field">
          Epochs
          <input type="number" min="1" value={f.epochs} onInput={text("epochs")} />
        </label>
        <label class="field">
          Batch size
          <input type="number" min="1" value={f.batch_size} onInput={text("batch_size")} />
        </label>
        <label class="field">
          Max frames
          <input type="number" min="10" value={f.max_frames} placeholder="all" onInput={text("max_frames")} />
        </label>
        <label class="field">
          Network
          <select value={f.net} onChange={(e) => set("net", (e.target as HTMLSelectElement).value as Form["net"])}>
            <option value="pilotnet">PilotNet</option>
            <option value="inception">Inception v3 (paper)</option>
          </select>
        </label>
        <label class="field">
          Seed
          <input type="number" min="0" value={f.seed} onInput={text("seed")} disabled={f.grid} />
        </label>
        <label class="field field--check">
          <input type="checkbox" checked={f.threshold} onChange={(e) => set("threshold", (e.target as HTMLInputElement).checked)} />
          Threshold f to its sign
        </label>
      </div>
      <fieldset class="fieldset">
        <legend>Evaluate when done</legend>
        <div class="form-grid">
          <label class="field">
            Track
            <select value={f.track} onChange={(e) => set("track", (e.target as HTMLSelectElement).value)}>
              {TRACKS.map((t) => (
                <option key={t}>{t}</option>
              ))}
            </select>
          </label>
          <label class="field">
            Trials
            <input type="number" min="1" max="100" value={f.trials} onInput={text("trials")} />
          </label>
          <label class="field">
            Max seconds per trial
            <input type="number" min="1" value={f.max_seconds} placeholder="no cap" onInput={text("max_seconds")} />
          </label>
        </div>
      </fieldset>
      <fieldset class="fieldset">
        <legend>
          <label class="field field--check">
            <input type="checkbox" checked={f.grid} onChange={(e) => set("grid", (e.target as HTMLInputElement).checked)} />
            Grid (every combination)
          </label>
        </legend>
        {f.grid && (
          <div class="form-grid">
            <label class="field">
              Seeds
              <input value={f.seeds} onInput={text("seeds")} />
            </label>
            <label class="field">
              α values
              <input value={f.alphas} onInput={text("alphas")} />
            </label>
            <label class="field">
              Learning rates
              <input value={f.lrs} onInput={text("lrs")} />
            </label>
          </div>
        )}
      </fieldset>
      <div class="form-actions">
        <button type="submit" class="button" disabled={busy || !snap}>
          {busy ? "Queueing…" : f.grid ? `Queue grid (${nJobs} jobs)` : "Queue job"}
        </button>
        {failure && (
          <p role="alert" class="error">
            {failure}
          </p>
        )}
      </div>
    </form>
  );
}
