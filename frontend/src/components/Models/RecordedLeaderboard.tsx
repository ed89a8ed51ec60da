import type { components } from "../../api/schema";
import { configLabel } from "./labels";
import { COLUMNS, MEANS, type RecordedKind } from "./recorded";

type Row = components["schemas"]["LeaderboardRow"];

/** The leaderboard of offline or replay evaluations: their own columns, best first (the
 * server's order: least error against θ + c, most autonomy). */
export function RecordedLeaderboard({
  rows,
  kind,
  selected,
  onOpen,
}: {
  rows: Row[];
  kind: RecordedKind;
  selected: number | null;
  onOpen: (modelId: number) => void;
}) {
  const cols = COLUMNS[kind];
  return (
    <div class="table-wrap">
      <p class="muted">{MEANS[kind]}</p>
      <table class="table" aria-label="Leaderboard">
        <thead>
          <tr>
            <th scope="col" class="num">
              #
            </th>
            <th scope="col">Model</th>
            <th scope="col">Configuration</th>
            {cols.map((c) => (
              <th key={c.key} scope="col" class="num" title={c.help}>
                {c.label}
              </th>
            ))}
          </tr>
        </thead>
        <tbody>
          {rows.map((r, i) => (
            <tr key={r.model_id} aria-selected={r.model_id === selected}>
              <td class="num">{i + 1}</td>
              <th scope="row">
                <button type="button" class="linkish" onClick={() => onOpen(r.model_id)}>
                  #{r.model_id} {r.model_name}
                </button>
              </th>
              <td>{configLabel(r.config)}</td>
              {cols.map((c) => (
                <td key={c.key} class="num">
                  {c.format(r.recorded?.[c.key])}
                </td>
              ))}
            </tr>
          ))}
        </tbody>
      </table>
    </div>
  );
}
