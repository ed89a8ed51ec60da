import type { components } from "../../api/schema";
import { num, pct } from "../../lib/charts";
import { FeedbackHistogram } from "../Charts/charts";

type Histogram = components["schemas"]["FeedbackHistogramPublic"];

/** The histogram of f with the positive / negative shares, overall and per drive. */
export function FeedbackSummary({ hist, title }: { hist: Histogram; title: string }) {
  return (
    <figure class="chart-card" style={{ margin: 0 }} aria-label={title}>
      <h3>{title}</h3>
      <p class="chart-caption">
        {hist.n.toLocaleString()} frames · normalizer{" "}
        {hist.normalizer_deg ? `${num(hist.normalizer_deg, 1)}°` : "–"} · mean f {num(hist.mean)}
      </p>
      <div class="tiles" role="group" aria-label="Feedback shares">
        <div class="tile">
          <div class="tile__value" style={{ color: "var(--ok)" }}>
            {pct(hist.positive, 1)}
          </div>
          <div class="tile__label">positive (f &gt; 0)</div>
        </div>
        <div class="tile">
          <div class="tile__value" style={{ color: "var(--bad)" }}>
            {pct(hist.negative, 1)}
          </div>
          <div class="tile__label">negative (f &lt; 0)</div>
        </div>
        <div class="tile">
          <div class="tile__value">{pct(hist.zero, 1)}</div>
          <div class="tile__label">zero</div>
        </div>
      </div>
      <FeedbackHistogram edges={hist.edges} counts={hist.counts} />
      {hist.per_drive.length > 1 && (
        <table class="table" aria-label="Feedback per drive">
          <thead>
            <tr>
              <th scope="col">Drive</th>
              <th scope="col" class="num">
                Frames
              </th>
              <th scope="col">Positive / negative</th>
            </tr>
          </thead>
          <tbody>
            {hist.per_drive.map((d) => (
              <tr key={d.drive_id ?? d.name}>
                <th scope="row">{d.name}</th>
                <td class="num">{d.n.toLocaleString()}</td>
                <td>
                  <div class="share" title={`${pct(d.positive)} positive, ${pct(d.negative)} negative`}>
                    <span style={{ width: `${d.positive * 100}%` }} />
                    <span style={{ width: `${d.negative * 100}%` }} />
                  </div>
                </td>
              </tr>
            ))}
          </tbody>
        </table>
      )}
    </figure>
  );
}
