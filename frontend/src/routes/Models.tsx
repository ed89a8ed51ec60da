import { useMemo, useState } from "preact/hooks";
import { modelsApi } from "../api/models";
import { ChartCard, ErrorBarChart } from "../components/Charts/charts";
import { Status } from "../components/Dashboard/project";
import { useLoad } from "../hooks/useLoad";
import "../components/Dashboard/dashboard.css";
import { Compare } from "../components/Models/Compare";
import { Evaluating } from "../components/Models/Evaluating";
import { configLabel, meanStd } from "../components/Models/labels";
import { ModelDetail } from "../components/Models/ModelDetail";
import { RecordedLeaderboard } from "../components/Models/RecordedLeaderboard";
import { isRecorded } from "../components/Models/recorded";
import { num } from "../lib/charts";
import { navigate, useLocation } from "../router";

/** The leaderboard: evaluation results per model and track, as the paper's bar charts. */
export function Models() {
  const { query } = useLocation();
  // ?project= (the links from a project's pages) scopes it to that project; else every project
  const projectId = Number(query.get("project")) || undefined;
  const board = useLoad(() => modelsApi.leaderboard(projectId), [projectId], 5000);
  const tracks = board.data?.tracks ?? [];
  const track = query.get("track") ?? tracks[0] ?? "";
  const rows = useMemo(
    () => (board.data?.rows ?? []).filter((r) => `${r.simulator}/${r.track}` === track),
    [board.data, track],
  );
  const groups = useMemo(
    () => (board.data?.groups ?? []).filter((g) => `${g.simulator}/${g.track}` === track),
    [board.data, track],
  );
  const kind = track.split("/")[0] ?? "";
  const [compare, setCompare] = useState<number[]>([]);
  const selected = Number(query.get("model")) || null;

  const go = (key: string, value: string) => {
    const q = new URLSearchParams(query);
    q.set(key, value);
    navigate(`/models?${q.toString()}`);
  };
  const toggle = (id: number) =>
    setCompare((old) => (old.includes(id) ? old.filter((x) => x !== id) : [...old, id].slice(-2)));
  const pair = compare.map((id) => rows.find((r) => r.model_id === id)).filter((r) => r !== undefined);

  const groupBars = useMemo(
    () =>
      groups.map((g) => ({
        label: `${configLabel(g.config)} (${g.time_lasted_s_over_runs.n} run${g.time_lasted_s_over_runs.n > 1 ? "s" : ""})`,
        spread: g.time_lasted_s_over_runs,
        color: g.config.threshold && g.config.alpha === 0 ? "#8a3ffc" : "#1d5fd1",
      })),
    [groups],
  );
  const modelBars = useMemo(
    () =>
      rows.slice(0, 12).flatMap((r) => {
        const s = r.metrics.time_lasted_s;
        return s
          ? [
              {
                label: `#${r.model_id}`,
                spread: s,
                color: r.config.threshold && r.config.alpha === 0 ? "#8a3ffc" : "#1d5fd1",
              },
            ]
          : [];
      }),
    [rows],
  );

  return (
    <section class="page" aria-labelledby="page-title">
      <header class="page-header">
        <h1 id="page-title">Models</h1>
        {tracks.length > 0 && (
          <label class="field field--inline">
            Track
            <select value={track} onChange={(e) => go("track", (e.target as HTMLSelectElement).value)}>
              {tracks.map((t) => (
                <option key={t}>{t}</option>
              ))}
            </select>
          </label>
        )}
        <p class="lede">
          How long each policy stays on the road in the simulator (time lasted), over its evaluation trials;
          for models trained on a car&apos;s drives, how they steer on held-out recorded drives (offline) and
          how far they would have got along them (replay). Pick one with Track.
        </p>
      </header>
      <Status loading={board.loading && !board.data} error={board.error} />
      {board.data && !rows.length && (
        <p class="empty">
          {(board.data.evaluating ?? []).length
            ? "No evaluated models yet: the first results come when the evaluations below finish."
            : "No evaluated models yet: queue a training job under Jobs."}
        </p>
      )}
      <Evaluating items={board.data?.evaluating ?? []} />
      {rows.length > 0 && isRecorded(kind) && (
        <section class="section" aria-labelledby="lb-title">
          <div class="section-head">
            <h2 id="lb-title">Leaderboard: {kind}</h2>
          </div>
          <RecordedLeaderboard
            rows={rows}
            kind={kind}
            selected={selected}
            onOpen={(id) => go("model", String(id))}
          />
        </section>
      )}
      {rows.length > 0 && !isRecorded(kind) && (
        <>
          <div class="grid-2">
            <ChartCard
              title="Time lasted per configuration"
              caption="Mean over training runs (seeds); whiskers: min–max of the runs' means, as in the paper"
            >
              <ErrorBarChart
                bars={groupBars}
                yLabel="seconds"
                label="Time lasted per configuration with min-max error bars"
              />
            </ChartCard>
            <ChartCard
              title="Time lasted per model"
              caption="Mean over trials; whiskers: ± one standard deviation"
            >
              <ErrorBarChart
                bars={modelBars}
                kind="std"
                yLabel="seconds"
                label="Time lasted per model with standard deviation error bars"
              />
            </ChartCard>
          </div>
          <section class="section" aria-labelledby="lb-title">
            <div class="section-head">
              <h2 id="lb-title">Leaderboard</h2>
              <span class="muted">Tick two models to compare them.</span>
            </div>
            <div class="table-wrap">
              <table class="table" aria-label="Leaderboard">
                <thead>
                  <tr>
                    <th scope="col" class="num">
                      #
                    </th>
                    <th scope="col">Model</th>
                    <th scope="col">Configuration</th>
                    <th scope="col" class="num">
                      Time lasted (s)
                    </th>
                    <th scope="col" class="num">
                      Min–max
                    </th>
                    <th scope="col" class="num">
                      Distance (m)
                    </th>
                    <th scope="col" class="num">
                      Cloning error
                    </th>
                    <th scope="col" class="num">
                      Trials
                    </th>
                    <th scope="col" class="actions">
                      Compare
                    </th>
                  </tr>
                </thead>
                <tbody>
                  {rows.map((r, i) => {
                    const t = r.metrics.time_lasted_s;
                    return (
                      <tr key={r.model_id} aria-selected={r.model_id === selected}>
                        <td class="num">{i + 1}</td>
                        <th scope="row">
                          <button
                            type="button"
                            class="linkish"
                            onClick={() => go("model", String(r.model_id))}
                          >
                            #{r.model_id} {r.model_name}
                          </button>
                        </th>
                        <td>
                          {configLabel(r.config)} <span class="muted">seed {String(r.config.seed)}</span>
                        </td>
                        <td class="num">{meanStd(t)}</td>
                        <td class="num">{t ? `${num(t.min, 1)}–${num(t.max, 1)}` : "–"}</td>
                        <td class="num">{num(r.metrics.distance_m?.mean, 0)}</td>
                        <td class="num">
                          {r.cloning_error_deg === null ? "–" : `${num(r.cloning_error_deg, 2)}°`}
                        </td>
                        <td class="num">{r.n_trials}</td>
                        <td class="actions">
                          <input
                            type="checkbox"
                            aria-label={`Compare model ${r.model_id}`}
                            checked={compare.includes(r.model_id)}
                            onChange={() => toggle(r.model_id)}
                          />
                        </td>
                      </tr>
                    );
                  })}
                </tbody>
              </table>
            </div>
          </section>
          {pair.length === 2 && <Compare a={pair[0]!} b={pair[1]!} />}
        </>
      )}
      {selected && <ModelDetail modelId={selected} />}
    </section>
  );
}
