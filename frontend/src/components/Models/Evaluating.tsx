import type { components } from "../../api/schema";
import { Link } from "../Link/Link";
import { evaluatingText } from "./evaluating";

type Pending = components["schemas"]["LeaderboardPending"];

/** The models whose evaluation is queued or running: on the leaderboard before their results. */
export function Evaluating({ items }: { items: Pending[] }) {
  if (!items.length) return null;
  return (
    <section class="section" aria-labelledby="evaluating-title">
      <div class="section-head">
        <h2 id="evaluating-title">Being evaluated</h2>
        <span class="muted">Ranked when their trials are done.</span>
      </div>
      <div class="table-wrap">
        <table class="table" aria-label="Models being evaluated">
          <thead>
            <tr>
              <th scope="col">Model</th>
              <th scope="col">Track</th>
              <th scope="col">Progress</th>
            </tr>
          </thead>
          <tbody>
            {items.map((e) => (
              <tr key={e.evaluation_id}>
                <th scope="row">
                  #{e.model_id} {e.model_name}
                </th>
                <td>
                  {e.simulator}/{e.track}
                </td>
                <td>
                  <div
                    class="progress"
                    role="progressbar"
                    aria-label={`Evaluation of model ${e.model_id}`}
                    aria-valuemin={0}
                    aria-valuemax={100}
                    aria-valuenow={Math.round(e.progress * 100)}
                  >
                    <span style={{ width: `${Math.round(e.progress * 100)}%` }} />
                  </div>
                  <Link href={`/jobs/${e.job_id}`}>{evaluatingText(e)}</Link>
                </td>
              </tr>
            ))}
          </tbody>
        </table>
      </div>
    </section>
  );
}
