import { useMemo, useState } from "preact/hooks";
import type { components } from "../../api/schema";
import { LineChart } from "../Charts/charts";
import { COLUMNS, MEANS, type RecordedKind } from "./recorded";

type Evaluation = components["schemas"]["EvaluationPublic"];
type Series = { t: number[]; predicted_deg: number[]; recorded_deg: number[]; target_deg: number[] };
type DriveRow = {
  drive_id?: number;
  name?: string;
  from_s?: number;
  metrics: Record<string, number>;
  series?: Series;
  /** Set when the drive was recorded with a camera the model was not trained on. */
  camera_warning?: string;
};

/** An offline or replay evaluation on the model page: its figures per drive and, offline, the
 * model's steering against the recorded and the asked-for steering over each drive. */
export function RecordedEvaluation({ ev, kind }: { ev: Evaluation; kind: RecordedKind }) {
  const drives = (ev.trial_rows ?? []).map((t) => t.result as unknown as DriveRow);
  const videos = (ev.trial_rows ?? []).map((t) => t.video_url ?? null);
  const [pick, setPick] = useState(0);
  const cols = COLUMNS[kind];
  const series = drives[pick]?.series;
  const lines = useMemo(
    () =>
      series
        ? [
            { label: "model", values: series.predicted_deg, color: "#1d5fd1" },
            { label: "recorded θ", values: series.recorded_deg, color: "#6f6f6f" },
            { label: "θ + c (asked for)", values: series.target_deg, color: "#24a148", dash: true },
          ]
        : [],
    [series],
  );
  return (
    <div>
      <p class="muted" style={{ margin: "0 0 0.4rem" }}>
        {MEANS[kind]}
      </p>
      {[...new Set(drives.map((d) => d.camera_warning).filter(Boolean))].map((w) => (
        <p key={w} role="note" aria-label="Another camera" class="error">
          Warning: {w}.
        </p>
      ))}
      <div class="table-wrap">
        <table class="table" aria-label={`${kind} evaluation per drive`}>
          <thead>
            <tr>
              <th scope="col">Drive</th>
              {cols.map((c) => (
                <th key={c.key} scope="col" class="num" title={c.help}>
                  {c.label}
                </th>
              ))}
            </tr>
          </thead>
          <tbody>
            {drives.map((d, i) => (
              <tr key={i} aria-selected={i === pick}>
                <th scope="row">
                  {kind === "offline" ? (
                    <button type="button" class="linkish" onClick={() => setPick(i)}>
                      {d.name || `drive ${d.drive_id ?? i + 1}`}
                    </button>
                  ) : (
                    <>
                      {d.name || `drive ${d.drive_id ?? i + 1}`}
                      {d.from_s ? <span class="muted"> from {Math.round(d.from_s)} s</span> : null}
                    </>
                  )}
                </th>
                {cols.map((c) => (
                  <td key={c.key} class="num">
                    {c.format(d.metrics[c.key])}
                  </td>
                ))}
              </tr>
            ))}
            {!drives.length && (
              <tr>
                <td colSpan={cols.length + 1} class="empty">
                  No drives evaluated yet.
                </td>
              </tr>
            )}
          </tbody>
        </table>
      </div>
      {videos[pick] && (
        <figure style={{ margin: "0.6rem 0 0" }}>
          <video
            class="trial-video"
            src={videos[pick]!}
            controls
            muted
            aria-label={`${drives[pick]?.name || "the drive"} with the model's and the recorded steering drawn on it`}
          />
          <figcaption class="muted">
            The evaluated frames with the steering drawn on them: model (blue), recorded θ (grey), θ + c asked
            for (green).
          </figcaption>
        </figure>
      )}
      {series && (
        <LineChart
          x={series.t}
          lines={lines}
          xLabel="time (s)"
          yLabel="steering (°)"
          label={`Steering on ${drives[pick]?.name || "the drive"}: model, recorded and asked for`}
          height={220}
        />
      )}
    </div>
  );
}
