import { meApi } from "../../api/me";
import type { components } from "../../api/schema";
import { useLoad } from "../../hooks/useLoad";
import { Link } from "../Link/Link";

type Task = components["schemas"]["DriveAlongTaskPublic"];

/** "Drive along with model N, track T, M minutes": what a task asks, in the queue's words. */
export function taskTitle(t: Task): string {
  const model = t.model_name ? `model ${t.model_id} (${t.model_name})` : `model ${t.model_id}`;
  return `Drive along with ${model}, track ${t.track} #${t.seed}, ${t.minutes} minutes`;
}

function taskStatus(t: Task): string {
  if (t.completed_at) return "Completed";
  if (t.round_status !== "running") return `Round ${t.round ?? ""} ${t.round_status}: nothing more to drive`;
  const driven = t.driven_s / 60;
  return driven > 0 ? `${driven.toFixed(1)} of ${t.minutes} min driven` : "To do";
}

/** The caller's drive-along tasks of live rounds (GET /api/me/drive-along-tasks): each opens the
 * Drive page preset with its model, track and seed (the task's url). Nothing when there are none. */
export function DriveAlongTasks() {
  const { data, error } = useLoad(() => meApi.driveAlongTasks(), [], 10_000);
  const items = data?.items ?? [];
  if (error)
    return (
      <p role="alert" class="error">
        Could not load your drive-along tasks: {error}
      </p>
    );
  if (!items.length) return null;
  const open = (t: Task) => !t.completed_at && t.round_status === "running";
  return (
    <table class="table queue" aria-label="Your drive-along tasks">
      <thead>
        <tr>
          <th scope="col">Drive along</th>
          <th scope="col">Project</th>
          <th scope="col">Round</th>
          <th scope="col">Status</th>
        </tr>
      </thead>
      <tbody>
        {items.map((t) => (
          <tr key={t.id}>
            <th scope="row">{open(t) ? <Link href={t.url}>{taskTitle(t)}</Link> : taskTitle(t)}</th>
            <td>{t.project}</td>
            <td>{t.round}</td>
            <td>{taskStatus(t)}</td>
          </tr>
        ))}
      </tbody>
    </table>
  );
}
