// The job form's parts around the training options: the presets, how the model is evaluated
// when its job is done, and the grid (every combination of seeds, α values and learning rates).
import type { Grid, Options } from "./trainingForm";

/** The presets as toggle buttons, and what the chosen one costs (or that the settings are custom). */
export function Presets({
  presets,
  chosen: name,
  onChoose,
}: {
  presets: Options["presets"];
  chosen: string | null;
  onChoose: (name: string) => void;
}) {
  const chosen = presets.find((p) => p.name === name);
  return (
    <>
      <div class="presets" role="group" aria-label="Presets" style={{ margin: "0.6rem 0" }}>
        {presets.map((p) => (
          <button
            key={p.name}
            type="button"
            class="preset"
            aria-pressed={name === p.name}
            onClick={() => onChoose(p.name)}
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
    </>
  );
}

export interface Evaluation {
  track: string;
  trials: string;
  maxSeconds: string;
}

export function EvaluateFields({
  tracks,
  value: v,
  onChange,
}: {
  tracks: string[];
  value: Evaluation;
  onChange: (next: Partial<Evaluation>) => void;
}) {
  return (
    <fieldset class="fieldset">
      <legend>Evaluate when done</legend>
      <div class="form-grid">
        <label class="field">
          Track
          <select
            value={v.track}
            onChange={(e) => onChange({ track: (e.target as HTMLSelectElement).value })}
          >
            {tracks.map((t) => (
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
            value={v.trials}
            onInput={(e) => onChange({ trials: (e.target as HTMLInputElement).value })}
          />
        </label>
        <label class="field">
          Max seconds per trial
          <input
            type="number"
            min="1"
            value={v.maxSeconds}
            placeholder="no cap"
            onInput={(e) => onChange({ maxSeconds: (e.target as HTMLInputElement).value })}
          />
        </label>
      </div>
    </fieldset>
  );
}

export function GridFields({ grid, onChange }: { grid: Grid; onChange: (grid: Grid) => void }) {
  const axis = (key: "seeds" | "alphas" | "lrs", title: string) => (
    <label class="field">
      {title}
      <input
        value={grid[key]}
        onInput={(e) => onChange({ ...grid, [key]: (e.target as HTMLInputElement).value })}
      />
    </label>
  );
  return (
    <fieldset class="fieldset">
      <legend>
        <label class="field field--check">
          <input
            type="checkbox"
            checked={grid.on}
            onChange={(e) => onChange({ ...grid, on: (e.target as HTMLInputElement).checked })}
          />
          Grid (every combination)
        </label>
      </legend>
      {grid.on && (
        <div class="form-grid">
          {axis("seeds", "Seeds")}
          {axis("alphas", "α values")}
          {axis("lrs", "Learning rates")}
        </div>
      )}
    </fieldset>
  );
}
