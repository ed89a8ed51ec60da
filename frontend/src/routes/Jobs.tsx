import { datasetsApi } from "../api/datasets";
import { jobsApi } from "../api/jobs";
import { ProjectPicker, Status } from "../components/Dashboard/project";
import { useProject } from "../hooks/useProject";
import { useLoad } from "../hooks/useLoad";
import { useProjectRole } from "../hooks/useProjectRole";
import "../components/Dashboard/dashboard.css";
import { JobDetail, StatusBadge } from "../components/Jobs/JobDetail";
import { JobForm } from "../components/Jobs/JobForm";
import { Link } from "../components/Link/Link";
import { duration, pct } from "../lib/charts";
import { etaSeconds } from "../lib/jobs";
import { deniedReason } from "../lib/roles";
import { navigate, useLocation } from "../router";

/** Training and evaluation jobs: queue one (or a grid), watch it, cancel it, read its curves. */
export function Jobs() {
  const { projects, project } = useProject();
  const { path, query } = useLocation();
  const detail = Number(path.split("/")[2]) || null;
  // links within the page keep its project: without it the page would show the first project
  const inProject = project ? `?project=${project.id}` : "";
  const datasets = useLoad(
    async () => (project ? datasetsApi.list(project.id) : { data: undefined, error: undefined }),
    [project?.id],
  );
  // the page's project's jobs only, like its snapshots (the API lists every project's otherwise)
  const jobs = useLoad(
    async () =>
      project ? jobsApi.list({ limit: 50, project_id: project.id }) : { data: undefined, error: undefined },
    [project?.id],
    2000,
  );
  const initialSnapshot = Number(query.get("snapshot")) || null;
  const reloadJobs = jobs.reload;
  const role = useProjectRole(project?.id);

  return (
    <section class="page" aria-labelledby="page-title">
      <header class="page-header">
        <h1 id="page-title">Jobs</h1>
        <ProjectPicker projects={projects} project={project} />
        <p class="lede">
          Queue training on a snapshot; each job is evaluated in the simulator when it succeeds.
        </p>
      </header>
      {detail && <JobDetail jobId={detail} onStatus={reloadJobs} />}
      {datasets.data && !datasets.data.items.some((d) => d.status === "ready") && (
        <p class="notice" role="note">
          No dataset snapshot is ready in this project yet: training needs one.{" "}
          <Link href={`/datasets${inProject}`}>Make a snapshot first</Link> (label some drives first), then
          come back; the smoke preset trains on it in seconds.
        </p>
      )}
      <div class="grid-2 section">
        {datasets.data ? (
          <JobForm
            key={initialSnapshot ?? 0}
            datasets={datasets.data.items}
            initialSnapshot={initialSnapshot}
            denied={role === undefined ? null : deniedReason(role, "queueJob")}
            onQueued={(ids) => {
              void jobs.reload();
              navigate(`/jobs/${ids[0]}${inProject}`);
            }}
          />
        ) : (
          <Status loading={datasets.loading} error={datasets.error} />
        )}
        <section class="table-wrap" aria-labelledby="jobs-title" style={{ alignSelf: "start" }}>
          <h2 id="jobs-title" style={{ padding: "0.8rem 0.8rem 0.3rem" }}>
            Recent jobs
          </h2>
          <Status loading={jobs.loading && !jobs.data} error={jobs.error} />
          <table class="table" aria-label="Jobs">
            <thead>
              <tr>
                <th scope="col">Job</th>
                <th scope="col">Status</th>
                <th scope="col" class="num">
                  Progress
                </th>
                <th scope="col" class="num">
                  ETA
                </th>
              </tr>
            </thead>
            <tbody>
              {(jobs.data?.items ?? []).map((j) => (
                <tr key={j.id} aria-selected={j.id === detail}>
                  <th scope="row">
                    <a
                      href={`/jobs/${j.id}${inProject}`}
                      onClick={(e) => {
                        e.preventDefault();
                        navigate(`/jobs/${j.id}${inProject}`);
                      }}
                    >
                      #{j.id} {j.kind === "evaluate" ? "eval" : "train"}
                    </a>{" "}
                    <span class="muted">{j.name}</span>
                  </th>
                  <td>
                    <StatusBadge status={j.status} />
                  </td>
                  <td class="num">{pct(j.progress)}</td>
                  <td class="num">{duration(etaSeconds(j))}</td>
                </tr>
              ))}
              {jobs.data && !jobs.data.items.length && (
                <tr>
                  <td colSpan={4} class="empty">
                    No jobs yet.
                  </td>
                </tr>
              )}
            </tbody>
          </table>
        </section>
      </div>
    </section>
  );
}
