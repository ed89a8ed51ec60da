import { useState } from "preact/hooks";
import { artifactUrl, modelsApi } from "../../api/models";
import { num } from "../../lib/charts";
import { Status } from "../Dashboard/project";
import { useLoad } from "../../hooks/useLoad";
import { Link } from "../Link/Link";
import { configLabel, meanStd } from "./labels";
import { SendToLabeling } from "./SendToLabeling";
import { CarExport } from "./CarExport";
import { RecordedEvaluation } from "./RecordedEvaluation";
import { COLUMNS, isRecorded } from "./recorded";
import "../Driving/driving.css";

/** One model: its config, its evaluations per track, every trial and the trials' videos. */
export function ModelDetail({ modelId }: { modelId: number }) {
  const model = useLoad(() => modelsApi.get(modelId), [modelId]);
  const evals = useLoad(() => modelsApi.evaluations(modelId), [modelId], 5000);
  const [video, setVideo] = useState<{ url: string; title: string } | null>(null);
  const m = model.data;
  return (
    <section class="card section" aria-labelledby="model-title">
      <Status loading={model.loading && !m} error={model.error ?? evals.error} />
      {m && (
        <>
          <div class="section-head">
            <h2 id="model-title">
              Model {m.id}: {m.name}
            </h2>
            <span class="muted">{configLabel(m.config)}</span>
            <span class="spacer" />
            {m.job_id && <Link href={`/jobs/${m.job_id}`}>training job #{m.job_id}</Link>}
            <a class="button button--quiet button--small" href={artifactUrl(m.id)}>
              Download
            </a>
          </div>
          <CarExport modelId={m.id} />
          {(evals.data?.items ?? []).map((ev) => (
            <div key={ev.id} style={{ marginTop: "0.8rem" }}>
              <h3 style={{ fontSize: "0.95rem", margin: "0 0 0.4rem" }}>
                {ev.simulator}/{ev.track} · {ev.trials} {isRecorded(ev.simulator) ? "drives" : "trials"} ·{" "}
                <span class={`badge badge--${ev.status}`}>{ev.status}</span>{" "}
                <span class="muted">
                  {isRecorded(ev.simulator)
                    ? COLUMNS[ev.simulator]
                        .slice(0, 2)
                        .map(
                          (c) =>
                            `${c.label} ${c.format((ev.summary[c.key] as { mean?: number } | undefined)?.mean)}`,
                        )
                        .join(" · ")
                    : `time lasted ${meanStd(ev.summary.time_lasted_s as never)} s`}
                </span>
              </h3>
              {isRecorded(ev.simulator) && <RecordedEvaluation ev={ev} kind={ev.simulator} />}
              {ev.simulator === "lanefollow" && (ev.trial_rows ?? []).length > 0 && (
                <SendToLabeling evaluationId={ev.id} trials={ev.trials} />
              )}
              {!isRecorded(ev.simulator) && (
                <div class="table-wrap">
                  <table class="table" aria-label={`Trials on ${ev.track}`}>
                    <thead>
                      <tr>
                        <th scope="col">Trial</th>
                        <th scope="col" class="num">
                          Time lasted (s)
                        </th>
                        <th scope="col" class="num">
                          Distance (m)
                        </th>
                        <th scope="col" class="num">
                          Mean |lateral| (m)
                        </th>
                        <th scope="col" class="num">
                          Interventions / km
                        </th>
                        <th scope="col">Ended by</th>
                        <th scope="col" class="actions">
                          Video
                        </th>
                      </tr>
                    </thead>
                    <tbody>
                      {(ev.trial_rows ?? []).map((t) => (
                        <tr key={t.trial}>
                          <th scope="row">{t.trial + 1}</th>
                          <td class="num">{num(t.time_lasted_s, 1)}</td>
                          <td class="num">{num(t.distance_m, 0)}</td>
                          <td class="num">{num(t.mean_abs_lateral_m, 2)}</td>
                          <td class="num">{num(t.interventions_per_km, 1)}</td>
                          <td>{t.reason.replace(/_/g, " ")}</td>
                          <td class="actions">
                            {t.video_url ? (
                              <button
                                type="button"
                                class="button button--quiet button--small"
                                onClick={() =>
                                  setVideo({
                                    url: t.video_url!,
                                    title: `Trial ${t.trial + 1} on ${ev.track}`,
                                  })
                                }
                              >
                                Play trial {t.trial + 1}
                              </button>
                            ) : (
                              "–"
                            )}
                          </td>
                        </tr>
                      ))}
                      {!(ev.trial_rows ?? []).length && (
                        <tr>
                          <td colSpan={7} class="empty">
                            No trials yet.
                          </td>
                        </tr>
                      )}
                    </tbody>
                  </table>
                </div>
              )}
            </div>
          ))}
          {video && (
            <figure style={{ margin: "1rem 0 0" }}>
              <video class="trial-video" src={video.url} controls autoplay muted aria-label={video.title} />
              <figcaption class="muted">{video.title}</figcaption>
            </figure>
          )}
        </>
      )}
    </section>
  );
}
