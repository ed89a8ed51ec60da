import { Link } from "../Link/Link";
import { num } from "../../lib/charts";
import type { Round } from "./roundsChart";

function lasted(m: Round["model"]): string {
  if (!m) return "–";
  const t = m.time_lasted_s;
  return t ? `${num(t.mean, 1)} ± ${num(t.std, 1)} s` : m.status;
}

/** A live round's task: who drives it and how far they are. */
export function taskLine(t: NonNullable<Round["tasks"]>[number]): string {
  const who = t.intervener ? `the ${t.intervener} intervener` : (t.username ?? `user ${t.user_id}`);
  const done = t.completed_at ? "done" : `${num(t.driven_s / 60, 1)} of ${num(t.minutes, 1)} min`;
  return `${who}: ${done}`;
}

/** Each round: what it trained on, where its chain is, and how long its model and BC lasted. */
export function RoundsTable({ rounds, onCancel }: { rounds: Round[]; onCancel?: (r: Round) => void }) {
  return (
    <div class="table-wrap">
      <table class="table" aria-label="Rounds">
        <thead>
          <tr>
            <th scope="col">Round</th>
            <th scope="col">Trained on</th>
            <th scope="col" class="num">
              Labeled minutes
            </th>
            <th scope="col">Status</th>
            <th scope="col">Model</th>
            <th scope="col">BC, same data</th>
            <th scope="col" class="num">
              Drives
            </th>
            <th scope="col" class="num" title="takeovers by a person on the drives the car's pilot drove">
              Interventions
            </th>
            <th scope="col" class="actions" />
          </tr>
        </thead>
        <tbody>
          {rounds.map((r) => (
            <tr key={r.id}>
              <th scope="row">{r.number}</th>
              <td>rounds {((r.spec.rounds as number[] | undefined) ?? []).join(", ")}</td>
              <td class="num">{num(r.labeled_minutes, 1)}</td>
              <td>
                <span class={`badge badge--${r.status}`}>{r.status === "running" ? r.step : r.status}</span>{" "}
                <span class="muted">{r.message}</span>
                {(r.tasks ?? []).length > 0 && (
                  <ul class="muted" aria-label={`Round ${r.number}'s drive-along tasks`}>
                    {(r.tasks ?? []).map((t) => (
                      <li key={t.id}>{taskLine(t)}</li>
                    ))}
                  </ul>
                )}
              </td>
              <td>
                {r.model?.model_id ? (
                  <Link href={`/models?project=${r.project_id}&model=${r.model.model_id}`}>
                    {lasted(r.model)}
                  </Link>
                ) : (
                  lasted(r.model)
                )}
              </td>
              <td>
                {r.bc?.model_id ? (
                  <Link href={`/models?project=${r.project_id}&model=${r.bc.model_id}`}>{lasted(r.bc)}</Link>
                ) : (
                  lasted(r.bc)
                )}
              </td>
              <td class="num">{r.drive_ids.length}</td>
              <td class="num">
                {r.engaged_share == null
                  ? "–"
                  : `${r.interventions} (pilot ${Math.round(r.engaged_share * 100)}%)`}
              </td>
              <td class="actions">
                {onCancel && r.status === "running" && (
                  <button
                    type="button"
                    class="button button--quiet button--small"
                    onClick={() => onCancel(r)}
                  >
                    Cancel
                  </button>
                )}
              </td>
            </tr>
          ))}
          {!rounds.length && (
            <tr>
              <td colSpan={9} class="empty">
                No round yet. Round 0 is the project's demonstrations and imports; start round 1 to train on
                them and send the model's own drives to labeling.
              </td>
            </tr>
          )}
        </tbody>
      </table>
    </div>
  );
}
