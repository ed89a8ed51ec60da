import { datasetsApi } from "../api/datasets";
import { ProjectPicker, Status } from "../components/Dashboard/project";
import { useProject } from "../hooks/useProject";
import { useLoad } from "../hooks/useLoad";
import { useProjectRole } from "../hooks/useProjectRole";
import { deniedReason } from "../lib/roles";
import "../components/Dashboard/dashboard.css";
import { ExportLinks } from "../components/Datasets/ExportLinks";
import { FeedbackSummary } from "../components/Datasets/FeedbackSummary";
import { labelsText, SnapshotForm } from "../components/Datasets/SnapshotForm";
import { Link } from "../components/Link/Link";
import { num } from "../lib/charts";
import { navigate, useLocation } from "../router";

/** Dataset snapshots: make one from drives and feedback parameters, inspect its feedback. */
export function Datasets() {
  const { projects, project, error: pErr, loading: pLoading } = useProject();
  const { query } = useLocation();
  const role = useProjectRole(project?.id);
  const cannotSnapshot = role === undefined ? null : deniedReason(role, "snapshot");
  const list = useLoad(
    async () => (project ? datasetsApi.list(project.id) : { data: undefined, error: undefined }),
    [project?.id],
  );
  const items = [...(list.data?.items ?? [])].reverse();
  const selected = Number(query.get("dataset")) || items[0]?.id || null;
  const hist = useLoad(
    async () => (selected ? datasetsApi.histogram(selected, 40) : { data: undefined, error: undefined }),
    [selected],
  );
  const select = (id: number) => {
    const q = new URLSearchParams(query);
    q.set("dataset", String(id));
    navigate(`/datasets?${q.toString()}`);
  };
  const current = items.find((d) => d.id === selected);

  return (
    <section class="page" aria-labelledby="page-title">
      <header class="page-header">
        <h1 id="page-title">Datasets</h1>
        <ProjectPicker projects={projects} project={project} />
        <p class="lede">
          Snapshots of drives and feedback parameters: immutable, so every model names exactly what it learned
          from.
        </p>
      </header>
      <Status loading={pLoading} error={pErr} />
      {project && cannotSnapshot && (
        <section class="card" aria-labelledby="new-snapshot-title">
          <h2 id="new-snapshot-title">New snapshot</h2>
          <p class="muted" role="note">
            {cannotSnapshot}
          </p>
        </section>
      )}
      {project && role !== undefined && !cannotSnapshot && (
        <SnapshotForm
          projectId={project.id}
          onCreated={(d) => {
            void list.reload();
            select(d.id);
          }}
        />
      )}
      {project && (
        <section class="section" aria-labelledby="snapshots-title">
          <h2 id="snapshots-title">Snapshots</h2>
          <Status loading={list.loading && !list.data} error={list.error} />
          <div class="grid-2">
            <div class="table-wrap" style={{ alignSelf: "start" }}>
              <table class="table" aria-label="Snapshots">
                <thead>
                  <tr>
                    <th scope="col">Name</th>
                    <th scope="col" class="num">
                      Frames
                    </th>
                    <th scope="col" class="num">
                      Drives
                    </th>
                    <th scope="col" class="num">
                      Normalizer
                    </th>
                    <th scope="col">Labels</th>
                    <th scope="col">Status</th>
                    <th scope="col" class="actions" />
                  </tr>
                </thead>
                <tbody>
                  {items.map((d) => (
                    <tr key={d.id} aria-selected={d.id === selected}>
                      <th scope="row">
                        <button type="button" class="linkish" onClick={() => select(d.id)}>
                          {d.name}
                        </button>
                      </th>
                      <td class="num">{d.n_frames.toLocaleString()}</td>
                      <td class="num">
                        {Array.isArray(d.params.drive_ids) ? d.params.drive_ids.length : "–"}
                      </td>
                      <td class="num">{d.normalizer_deg ? `${num(d.normalizer_deg, 1)}°` : "–"}</td>
                      <td>{labelsText(d.params)}</td>
                      <td>
                        <span
                          class={`badge badge--${d.status === "ready" ? "succeeded" : d.status === "failed" ? "failed" : "queued"}`}
                        >
                          {d.status}
                        </span>
                      </td>
                      <td class="actions">
                        {d.status === "ready" && (
                          <Link
                            href={`/jobs?project=${d.project_id}&snapshot=${d.id}`}
                            class="button button--small"
                          >
                            Train
                          </Link>
                        )}
                      </td>
                    </tr>
                  ))}
                  {!items.length && !list.loading && (
                    <tr>
                      <td colSpan={7} class="empty">
                        No snapshots yet.
                      </td>
                    </tr>
                  )}
                </tbody>
              </table>
            </div>
            <div>
              {project && current?.status === "ready" && (
                <ExportLinks projectId={project.id} datasetId={current.id} name={current.name} />
              )}
              {hist.data && current && (
                <FeedbackSummary hist={hist.data} title={`Feedback in “${current.name}”`} />
              )}
              <Status loading={hist.loading && !!selected && !hist.data} error={hist.error} />
            </div>
          </div>
        </section>
      )}
    </section>
  );
}
