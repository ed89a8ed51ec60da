import { useEffect, useMemo, useRef, useState } from "preact/hooks";
import { api } from "../../api/client";
import { errorMessage } from "../../api/errors";
import type { components } from "../../api/schema";
import { curveSeries, duration, num, pct } from "../../lib/charts";
import { etaSeconds } from "../../lib/jobs";
import { ChartCard, LineChart } from "../Charts/charts";
import { Status } from "../Dashboard/project";
import { useLoad } from "../../hooks/useLoad";
import { Link } from "../Link/Link";
import { evaluatingText } from "../Models/evaluating";
import { meanStd } from "../Models/labels";

type Job = components["schemas"]["JobPublic"];
type TrainRecord = components["schemas"]["TrainJobRecord"];
type Metric = components["schemas"]["JobMetricPublic"];

export const TERMINAL = ["succeeded", "failed", "cancelled"];

export function StatusBadge({ status }: { status: string }) {
  return <span class={`badge badge--${status}`}>{status}</span>;
}

/** Polls the job (1 s while it runs) and its new metric rows; curves of loss and cloning error. */
export function JobDetail({ jobId, onStatus }: { jobId: number; onStatus?: (status: string) => void }) {
  const [live, setLive] = useState(true);
  const job = useLoad(
    () => api.GET("/api/jobs/{job_id}", { params: { path: { job_id: jobId } } }),
    [jobId],
    live ? 1000 : null,
  );
  const [rows, setRows] = useState<Metric[]>([]);
  const lastId = useRef(0);
  const [cancelError, setCancelError] = useState<string | null>(null);

  useEffect(() => {
    setRows([]);
    lastId.current = 0;
  }, [jobId]);

  const status = job.data?.status;
  useEffect(() => {
    if (!status) return;
    onStatus?.(status);
    if (TERMINAL.includes(status)) setLive(false);
  }, [status, onStatus]);

  useEffect(() => {
    let stop = false;
    const pull = async () => {
      const { data } = await api.GET("/api/jobs/{job_id}/metrics", {
        params: { path: { job_id: jobId }, query: { after_id: lastId.current } },
      });
      if (stop || !data || !data.items.length) return;
      lastId.current = data.items[data.items.length - 1]!.id;
      setRows((old) => [...old, ...data.items]);
    };
    void pull();
    const timer = live ? window.setInterval(() => void pull(), 1500) : undefined;
    return () => {
      stop = true;
      if (timer) window.clearInterval(timer);
    };
  }, [jobId, live]);

  const curves = useMemo(() => {
    const loss = curveSeries(rows, [
      { key: "train_loss", kind: "step" },
      { key: "val_loss", kind: "epoch" },
    ]);
    const clone = curveSeries(rows, [
      { key: "train_cloning_error_deg", kind: "step" },
      { key: "cloning_error_deg", kind: "epoch" },
    ]);
    return {
      loss: {
        x: loss.steps,
        lines: [
          { label: "train loss", values: loss.series[0]! },
          { label: "validation loss", values: loss.series[1]!, points: true, color: "#d1461d" },
        ],
      },
      clone: {
        x: clone.steps,
        lines: [
          { label: "train (batch)", values: clone.series[0]!, color: "#007d79" },
          { label: "validation", values: clone.series[1]!, points: true, color: "#8a3ffc" },
        ],
      },
    };
  }, [rows]);

  const cancel = async () => {
    setCancelError(null);
    const { error } = await api.POST("/api/jobs/{job_id}/cancel", { params: { path: { job_id: jobId } } });
    if (error) setCancelError(errorMessage(error));
    void job.reload();
  };

  const j = job.data;
  return (
    <section class="card" aria-labelledby="job-title">
      <Status loading={job.loading && !j} error={job.error} />
      {j && (
        <>
          <div class="section-head">
            <h2 id="job-title">
              Job {j.id}: {j.name}
            </h2>
            <StatusBadge status={j.status} />
            <span class="spacer" />
            {!TERMINAL.includes(j.status) && (
              <button
                type="button"
                class="button button--danger button--quiet button--small"
                onClick={() => void cancel()}
                disabled={j.cancel_requested}
              >
                {j.cancel_requested ? "Cancelling…" : "Cancel"}
              </button>
            )}
          </div>
          <JobProgress job={j} />
          {j.kind === "train" && "loss" in j.config && <TrainSettings config={j.config} />}
          {cancelError && (
            <p role="alert" class="error">
              {cancelError}
            </p>
          )}
          {j.error && (
            <pre class="error-box" role="alert" aria-label="Job error">
              {j.error}
            </pre>
          )}
          {j.kind === "train" && (j.model_id ?? null) !== null && (
            <>
              <p class="notice">
                Model {j.model_id} registered.{" "}
                <Link href={`/models?project=${j.project_id}&model=${j.model_id}`}>
                  See it on the leaderboard
                </Link>
              </p>
              <ModelEvaluations modelId={j.model_id!} />
            </>
          )}
          {j.kind === "evaluate" && j.model_id && (
            <p class="muted">
              Evaluates <Link href={`/models?model=${j.model_id}`}>model {j.model_id}</Link>
            </p>
          )}
          {j.kind === "evaluate" && j.model_id && (
            <EvaluationResult jobId={j.id} modelId={j.model_id} done={TERMINAL.includes(j.status)} />
          )}
          {j.kind === "train" && (
            <div class="grid-2" style={{ marginTop: "1rem" }}>
              <ChartCard title="Loss" caption="Per optimizer step (train) and per epoch end (validation)">
                <LineChart
                  x={curves.loss.x}
                  lines={curves.loss.lines}
                  xLabel="step"
                  yLabel="loss"
                  label="Training curve of the loss"
                />
              </ChartCard>
              <ChartCard title="Cloning error" caption="Mean |θ̂ − θ| in degrees on frames with f > 0">
                <LineChart
                  x={curves.clone.x}
                  lines={curves.clone.lines}
                  xLabel="step"
                  yLabel="degrees"
                  label="Training curve of the cloning error"
                />
              </ChartCard>
            </div>
          )}
        </>
      )}
    </section>
  );
}

/** What the job trains with, as stored when it was queued: the learning rate is the one the
 * optimizer gets (the network's default resolved by the server, not by the form). */
function TrainSettings({ config: c }: { config: TrainRecord }) {
  const bc = c.threshold && c.alpha === 0;
  return (
    <p class="muted" aria-label="Training settings" style={{ margin: "0.35rem 0 0", fontSize: "0.85rem" }}>
      {c.loss}
      {bc ? " (behavioral cloning)" : ` · α ${c.alpha}`} · lr {c.lr ?? "the network's default"} · batch{" "}
      {c.batch_size} · up to {c.epochs} epochs · seed {c.seed}
    </p>
  );
}

export function JobProgress({ job }: { job: Job }) {
  const eta = etaSeconds(job);
  return (
    <div>
      <div
        class="progress"
        role="progressbar"
        aria-label={`Progress of job ${job.id}`}
        aria-valuemin={0}
        aria-valuemax={100}
        aria-valuenow={Math.round(job.progress * 100)}
      >
        <span style={{ width: `${Math.round(job.progress * 100)}%` }} />
      </div>
      <p class="muted" style={{ margin: "0.35rem 0 0", fontSize: "0.85rem" }} aria-live="polite">
        {pct(job.progress)} · {job.message || job.status}
        {job.total_steps ? ` · step ${job.step} of ${job.total_steps}` : ""}
        {eta !== null ? ` · about ${duration(eta)} left` : ""}
        {job.attempts > 1 ? ` · attempt ${job.attempts}` : ""}
        {job.worker ? ` · ${job.worker}` : ""}
      </p>
    </div>
  );
}

/** An evaluation job's result: its evaluation's summary and trials (from the model's evaluations). */
function EvaluationResult({ jobId, modelId, done }: { jobId: number; modelId: number; done: boolean }) {
  const evals = useLoad(
    () => api.GET("/api/models/{model_id}/evaluations", { params: { path: { model_id: modelId } } }),
    [modelId, done],
    done ? null : 3000,
  );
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
function ModelEvaluations({ modelId }: { modelId: number }) {
  const [live, setLive] = useState(true);
  const evals = useLoad(
    () => api.GET("/api/models/{model_id}/evaluations", { params: { path: { model_id: modelId } } }),
    [modelId],
    live ? 2000 : null,
  );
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
