import { useMemo } from "preact/hooks";
import { ChartCard, LineChart } from "../Charts/charts";
import { PALETTE } from "../../lib/charts";
import { type Round, roundSeries, timeRange } from "./roundsChart";

/** Time lasted per round against the labeled minutes it trained on, next to BC on the same data. */
export function RoundsChart({ rounds }: { rounds: Round[] }) {
  const s = useMemo(() => roundSeries(rounds), [rounds]);
  const lines = useMemo(
    () => [
      { label: "model of the round", values: s.model, color: PALETTE[0], points: true },
      { label: "behavioral cloning, same data", values: s.bc, color: PALETTE[1], points: true, dash: true },
    ],
    [s],
  );
  if (!s.minutes.length)
    return <p class="empty">No round has an evaluated model yet: the chart fills in as rounds finish.</p>;
  return (
    <ChartCard
      title="Time lasted per round"
      caption={`Mean over each model's evaluation trials, against the minutes of labeled driving it trained on (rounds ${s.numbers.join(", ")}).`}
    >
      <LineChart
        x={s.minutes}
        lines={lines}
        xLabel="labeled minutes"
        yLabel="time lasted (s)"
        yRange={timeRange(s)}
        height={220}
        label="Time lasted per round against labeled minutes"
      />
    </ChartCard>
  );
}
