import { useState } from "preact/hooks";
import { modelsApi } from "../api/models";
import { simDriveApi } from "../api/simDrive";
import { ProjectPicker, Status } from "../components/Dashboard/project";
import { useLoad } from "../hooks/useLoad";
import { useProject } from "../hooks/useProject";
import { useProjectRole } from "../hooks/useProjectRole";
import { deniedReason } from "../lib/roles";
import { useLocation } from "../router";
import "../components/Dashboard/dashboard.css";
import { DriveSim } from "../components/Driving/DriveSim";
import "../components/Driving/driving.css";

function randomSeed(): number {
  return Math.floor(Math.random() * 1_000_000);
}

/** A number from the page's query, or null. */
function queryNumber(query: URLSearchParams, name: string): number | null {
  const v = query.get(name);
  return v !== null && /^\d+$/.test(v) ? Number(v) : null;
}

/** /drive: drive the built-in simulator with the gamepad (or arrow keys) and save the drive to a
 * project; or drive along with a trained model of the project, taking the wheel when it goes wrong.
 * A live round's task opens it as /drive?project=&model=&track=&seed=&task= (the URL contract of
 * backend/services/drive_along_tasks.py): preset with the task's model, track and seed, which the
 * server checks against the task; an annotator may drive then. */
export function Drive() {
  const { projects, project, error, loading } = useProject();
  const { query } = useLocation();
  const taskId = queryNumber(query, "task");
  const task = useLoad(
    async () => (taskId !== null ? simDriveApi.task(taskId) : { data: undefined, error: undefined }),
    [taskId],
  );
  const options = useLoad(() => simDriveApi.options(), []);
  const models = useLoad(
    () => (project ? modelsApi.list(project.id) : Promise.resolve({ data: { items: [] } })),
    [project?.id],
  );
  const [modelId, setModelId] = useState<number | null>(() => queryNumber(query, "model"));
  const [track, setTrack] = useState(() => query.get("track") || "easy");
  const [seed, setSeed] = useState(() => queryNumber(query, "seed") ?? randomSeed());
  const [kind, setKind] = useState("optimal");
  const [driving, setDriving] = useState(false);
  const opts = options.data;
  const role = useProjectRole(project?.id);
  // a task's annotator drives for it (the server checks the task is theirs)
  const denied =
    role === undefined || (taskId !== null && role !== "viewer") ? null : deniedReason(role, "drive");
  const forTask = taskId !== null;
  return (
    <section class="page" aria-labelledby="page-title">
      <header class="page-header">
        <h1 id="page-title">Drive</h1>
        <ProjectPicker projects={projects} project={project} />
        <p class="lede">
          Record a demonstration in the simulator: optimal driving, swerves or lane changes. Or drive along
          with a trained model: it steers, you take the wheel when it goes wrong, and what you did becomes its
          labels. The drive is saved to the project and can be labeled like any other.
        </p>
      </header>
      <Status loading={loading || options.loading} error={error ?? options.error} />
      {!loading && !project && <p class="empty">Create a project on the Admin page first.</p>}
      {forTask && task.data && (
        <p class="card" role="note" aria-label="Drive-along task">
          Drive-along task of round {task.data.round}: drive along with model {task.data.model_id} on{" "}
          {task.data.track} #{task.data.seed} for {task.data.minutes} minutes —{" "}
          {task.data.completed_at
            ? "complete."
            : `${(task.data.remaining_s / 60).toFixed(1)} min still to drive.`}
        </p>
      )}
      {project && opts && !driving && (
        <form
          class="card drive__setup"
          aria-label="Choose a track"
          onSubmit={(e) => {
            e.preventDefault();
            if (!denied) setDriving(true);
          }}
        >
          <label class="field">
            Driver
            <select
              disabled={forTask}
              value={modelId === null ? "" : String(modelId)}
              onChange={(e) => {
                const v = (e.target as HTMLSelectElement).value;
                setModelId(v ? Number(v) : null);
              }}
            >
              <option value="">Me (record a demonstration)</option>
              {(models.data?.items ?? []).map((m) => (
                <option key={m.id} value={String(m.id)}>
                  Drive along with {m.name || `model ${m.id}`} (#{m.id})
                </option>
              ))}
            </select>
          </label>
          <label class="field">
            Track
            <select
              disabled={forTask}
              value={track}
              onChange={(e) => setTrack((e.target as HTMLSelectElement).value)}
            >
              {opts.tracks.map((t) => (
                <option key={t} value={t}>
                  {t}
                </option>
              ))}
            </select>
          </label>
          <label class="field">
            Seed
            <input
              type="number"
              disabled={forTask}
              min={0}
              step={1}
              value={seed}
              onInput={(e) =>
                setSeed(Math.max(0, Math.floor(Number((e.target as HTMLInputElement).value) || 0)))
              }
            />
          </label>
          <label class="field" hidden={modelId !== null}>
            Kind
            <select value={kind} onChange={(e) => setKind((e.target as HTMLSelectElement).value)}>
              {opts.kinds.map((k) => (
                <option key={k.id} value={k.id}>
                  {k.label}
                </option>
              ))}
            </select>
          </label>
          <button
            type="submit"
            class="button"
            disabled={role === undefined || !!denied}
            aria-describedby={denied ? "drive-denied" : undefined}
          >
            {modelId === null ? "Drive" : "Drive along"}
          </button>
          {denied && (
            <p id="drive-denied" class="muted" role="note">
              {denied}
            </p>
          )}
        </form>
      )}
      {project && opts && driving && (
        <DriveSim
          key={`${project.id}-${track}-${seed}-${modelId ?? "me"}`}
          projectId={project.id}
          options={opts}
          track={track}
          seed={seed}
          kind={kind}
          modelId={modelId}
          taskId={taskId}
          onLeave={() => {
            setDriving(false);
            if (forTask) void task.reload();
          }}
        />
      )}
    </section>
  );
}
