import { useMemo } from "preact/hooks";
import { drivesApi } from "../../api/drives";
import type { components } from "../../api/schema";
import { num, PALETTE, pct } from "../../lib/charts";
import { ChartCard, LineChart } from "../Charts/charts";
import { Status } from "./project";
import { useLoad } from "../../hooks/useLoad";
import { SyntheticBadge } from "../Drives/synthetic";

type Agreement = components["schemas"]["AgreementPublic"];

const mmss = (s: number) => `${Math.floor(s / 60)}:${String(Math.floor(s % 60)).padStart(2, "0")}`;

/** Pairwise agreement of a drive's annotators and where on the drive they disagree. */
export function AgreementPanel({ driveId }: { driveId: number }) {
  const { data, error, loading } = useLoad(() => drivesApi.agreement(driveId, 240), [driveId]);
  return (
    <section class="section" aria-labelledby="agreement-title">
      <h2 id="agreement-title">Agreement{data ? ` on ${data.name}` : ""}</h2>
      <Status loading={loading && !data} error={error} />
      {data && <AgreementView data={data} />}
    </section>
  );
}

function AgreementView({ data }: { data: Agreement }) {
  const tl = data.timeline;
  const cLines = useMemo(
    () =>
      Object.entries(tl.c_deg).map(([name, values], i) => ({
        label: name,
        values,
        color: PALETTE[i % PALETTE.length],
      })),
    [tl],
  );
  const disagreement = useMemo(
    () => [
      { label: "spread of c (deg)", values: tl.spread_deg, color: "#8a3ffc" },
      {
        label: "frames with opposite f (%)",
        values: tl.sign_disagreement.map((v) => (v === null ? null : v * 100)),
        color: "#b42318",
        dash: true,
        right: true,
      },
    ],
    [tl],
  );
  if (data.annotators.length < 2) {
    return (
      <p class="empty">Only {data.annotators.length} annotator labeled this drive: nothing to compare yet.</p>
    );
  }
  return (
    <>
      <div class="table-wrap">
        <table class="table" aria-label="Agreement between annotators">
          <thead>
            <tr>
              <th scope="col">Annotators</th>
              <th scope="col" class="num">
                Shared frames
              </th>
              <th scope="col" class="num">
                Correlation of c
              </th>
              <th scope="col" class="num">
                … beyond ε
              </th>
              <th scope="col" class="num">
                Same sign of f
              </th>
              <th scope="col" class="num">
                Mean |Δc|
              </th>
            </tr>
          </thead>
          <tbody>
            {data.pairs.map((p) => (
              <tr key={`${p.a}-${p.b}`}>
                <th scope="row">
                  {p.a} {data.synthetic?.includes(p.a) && <SyntheticBadge />} · {p.b}{" "}
                  {data.synthetic?.includes(p.b) && <SyntheticBadge />}
                </th>
                <td class="num">{p.n_frames.toLocaleString()}</td>
                <td class="num">{num(p.pearson_r)}</td>
                <td class="num">{num(p.pearson_r_outside_eps)}</td>
                <td class="num">{pct(p.feedback_sign_agreement, 1)}</td>
                <td class="num">{num(p.mean_abs_diff_deg, 1)}°</td>
              </tr>
            ))}
          </tbody>
        </table>
      </div>
      <div class="grid-2 section">
        <ChartCard
          title="Corrections along the drive"
          caption={`Mean c per bin, degrees (ε = ${String(data.params.eps_deg)}°)`}
        >
          <LineChart
            x={tl.t}
            lines={cLines}
            xLabel="drive time"
            yLabel="c (deg)"
            xFormat={mmss}
            label="Each annotator's corrections along the drive"
          />
        </ChartCard>
        <ChartCard
          title="Disagreement along the drive"
          caption="Spread of c between annotators and share of frames whose feedback signs differ"
        >
          <LineChart
            x={tl.t}
            lines={disagreement}
            xLabel="drive time"
            yLabel="spread (deg)"
            y2Label="opposite f (%)"
            xFormat={mmss}
            label="Per-frame disagreement on the drive's timeline"
          />
        </ChartCard>
      </div>
    </>
  );
}
