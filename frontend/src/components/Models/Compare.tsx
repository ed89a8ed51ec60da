import { Fragment } from "preact";
import type { components } from "../../api/schema";
import { num } from "../../lib/charts";
import { ErrorBarChart } from "../Charts/charts";
import { configLabel, meanStd } from "./labels";

type Row = components["schemas"]["LeaderboardRow"];

const METRICS: { key: string; label: string; unit: string; higher: boolean }[] = [
  { key: "time_lasted_s", label: "Time lasted", unit: "s", higher: true },
  { key: "distance_m", label: "Distance", unit: "m", higher: true },
  { key: "mean_abs_lateral_m", label: "Mean |lateral offset|", unit: "m", higher: false },
  { key: "interventions_per_km", label: "Interventions", unit: "/km", higher: false },
];

/** Two models on the same track side by side; the better value of each metric in green. */
export function Compare({ a, b }: { a: Row; b: Row }) {
  const better = (key: string, higher: boolean, mine: Row, other: Row) => {
    const x = mine.metrics[key]?.mean;
    const y = other.metrics[key]?.mean;
    if (x === undefined || y === undefined) return false;
    return higher ? x > y : x < y;
  };
  return (
    <section class="section" aria-labelledby="compare-title">
      <h2 id="compare-title">Side by side</h2>
      <div class="compare">
        {[a, b].map((m, i) => {
          const other = i === 0 ? b : a;
          return (
            <div class="card" key={m.model_id} aria-label={`Model ${m.model_id}`} role="group">
              <h3 style={{ margin: "0 0 0.2rem" }}>
                Model {m.model_id}: {m.model_name}
              </h3>
              <p class="muted" style={{ margin: "0 0 0.6rem" }}>
                {configLabel(m.config)} · seed {String(m.config.seed)} · {m.n_trials} trials on {m.track}
              </p>
              <dl class="kv">
                {METRICS.map((k) => (
                  <Fragment key={k.key}>
                    <dt>{k.label}</dt>
                    <dd class={better(k.key, k.higher, m, other) ? "better" : ""}>
                      {meanStd(m.metrics[k.key], 1)} {k.unit}
                    </dd>
                  </Fragment>
                ))}
                <dt>Cloning error</dt>
                <dd>{num(m.cloning_error_deg, 2)}°</dd>
                <dt>Validation loss</dt>
                <dd>{num(m.val_loss, 4)}</dd>
              </dl>
            </div>
          );
        })}
      </div>
      <div class="chart-card" style={{ marginTop: "1rem" }}>
        <h3>Time lasted, mean with min–max over trials</h3>
        <ErrorBarChart
          bars={[a, b].flatMap((m) => {
            const s = m.metrics.time_lasted_s;
            const bc = m.config.threshold && m.config.alpha === 0;
            return s
              ? [
                  {
                    label: `#${m.model_id} ${configLabel(m.config)}`,
                    spread: s,
                    color: bc ? "#8a3ffc" : "#1d5fd1",
                  },
                ]
              : [];
          })}
          yLabel="seconds"
          label="Time lasted of the two models"
          height={220}
        />
      </div>
    </section>
  );
}
