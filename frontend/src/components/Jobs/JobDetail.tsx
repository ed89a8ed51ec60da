import { useEffect, useState } from "preact/hooks";
import { jobsApi } from "../../api/jobs";
import { errorMessage } from "../../api/errors";
import type { components } from "../../api/schema";
import { duration, pct } from "../../lib/charts";
import { etaSeconds } from "../../lib/jobs";
import { ChartCard, LineChart } from "../Charts/charts";
import { Status } from "../Dashboard/project";
import { useLoad } from "../../hooks/useLoad";
import { Link } from "../Link/Link";
import { EvaluationResult, ModelEvaluations } from "./JobEvaluations";
import { TERMINAL } from "./status";
import { useJobCurves } from "./useJobCurves";

type Job = components["schemas"]["JobPublic"];
type TrainRecord = components["schemas"]["TrainJobRecord"];

export function StatusBadge({ status }: { status: string }) {
  return <span class={`badge badge--${status}`}>{status}</span>;
}

/** Polls the job (1 s while it runs) and its new metric rows; curves of loss and cloning error. */
export function JobDetail({ jobId, onStatus }: { jobId: number; onStatus?: (status: string) => void }) {
  const [live, setLive] = useState(true);
  const job = useLoad(() => jobsApi.get(jobId), [jobId], live ? 1000 : null);
  const [cancelError, setCancelError] = useState<string | null>(null);

  const status = job.data?.status;
  useEffect(() => {
    if (!status) return;
    onStatus?.(status);
    if (TERMINAL.includes(status)) setLive(false);
  }, [status, onStatus]);

  const curves = useJobCurves(jobId, live);

  const cancel = async () => {
    setCancelError(null);
    const { error } = await jobsApi.cancel(jobId);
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
