// A job's evaluations on the job page: an evaluation job's result, and the evaluations a
// training job's model got when it succeeded (progress and ETA until each is done).
import { useEffect, useState } from "preact/hooks";
import { modelsApi } from "../../api/models";
import { useLoad } from "../../hooks/useLoad";
import { num } from "../../lib/charts";
import { Status } from "../Dashboard/project";
import { Link } from "../Link/Link";
import { evaluatingText } from "../Models/evaluating";
import { meanStd } from "../Models/labels";
import { TERMINAL } from "./status";

/** An evaluation job's result: its evaluation's summary and trials (from the model's evaluations). */
export function EvaluationResult({
  jobId,
  modelId,
  done,
}: {
  jobId: number;
  modelId: number;
  done: boolean;
}) {
  const evals = useLoad(() => modelsApi.evaluations(modelId), [modelId, done], done ? null : 3000);
  const ev = (evals.data?.items ?? []).find((e) => e.job_id === jobId);
  if (!ev) return <Status loading={evals.loading} error={evals.error} />;
  return (
    <section aria-label="Evaluation result" style={{ marginTop: "0.8rem" }}>
      <h3 style={{ fontSize: "0.95rem", margin: "0 0 0.4rem" }}>
        {ev.simulator}/{ev.track} · {ev.trials} trials ·{" "}
        <span class={`badge badge--${ev.status}`}>{ev.status}</span>
      </h3>
      {(ev.trial_rows ?? []).length > 0 ? (
        <p>
          Time lasted {meanStd(ev.summary.time_lasted_s as never)} s · distance{" "}
          {num(
            (ev.trial_rows ?? []).reduce((s, t) => s + t.distance_m, 0) /
              Math.max(1, (ev.trial_rows ?? []).length),
            0,
          )}{" "}
          m per trial · {(ev.trial_rows ?? []).map((t) => t.reason.replace(/_/g, " ")).join(", ")}.{" "}
          <Link href={`/models?model=${modelId}`}>Trials and videos</Link>
        </p>
      ) : (
        <p class="muted">No trials yet.</p>
      )}
    </section>
  );
}

/** A training job's evaluations (queued when it succeeded): progress and ETA until each is done. */
export function ModelEvaluations({ modelId }: { modelId: number }) {
  const [live, setLive] = useState(true);
  const evals = useLoad(() => modelsApi.evaluations(modelId), [modelId], live ? 2000 : null);
  const items = evals.data?.items ?? [];
  const running = items.some((e) => !TERMINAL.includes(e.status));
  useEffect(() => {
    if (evals.data && !running) setLive(false);
  }, [evals.data, running]);
  if (!items.length) return <Status loading={evals.loading} error={evals.error} />;
  return (
    <section aria-label="Evaluations of this model" style={{ marginTop: "0.8rem" }}>
      <h3 style={{ fontSize: "0.95rem", margin: "0 0 0.4rem" }}>Evaluation</h3>
      {items.map((e) => (
        <div key={e.id} style={{ marginBottom: "0.6rem" }}>
          <p style={{ margin: "0 0 0.3rem" }}>
            {e.simulator}/{e.track} · <span class={`badge badge--${e.status}`}>{e.status}</span>
            {e.job_id ? (
              <>
                {" "}
                · <Link href={`/jobs/${e.job_id}`}>job {e.job_id}</Link>
              </>
            ) : null}
          </p>
          {TERMINAL.includes(e.status) ? (
            <p class="muted" style={{ margin: 0 }}>
              {e.status === "succeeded"
                ? `Time lasted ${meanStd(e.summary.time_lasted_s as never)} s over ${e.trials} trials.`
                : e.message || e.status}
            </p>
          ) : (
            <>
              <div
                class="progress"
                role="progressbar"
                aria-label={`Progress of evaluation ${e.id}`}
                aria-valuemin={0}
                aria-valuemax={100}
                aria-valuenow={Math.round(e.progress * 100)}
              >
                <span style={{ width: `${Math.round(e.progress * 100)}%` }} />
              </div>
              <p class="muted" style={{ margin: "0.35rem 0 0", fontSize: "0.85rem" }} aria-live="polite">
                {evaluatingText({
                  ...e,
                  eta_s: e.eta_s ?? null,
                  trials_done: e.trials_done ?? 0,
                  progress: e.progress ?? 0,
                })}
              </p>
            </>
          )}
        </div>
      ))}
    </section>
  );
}
