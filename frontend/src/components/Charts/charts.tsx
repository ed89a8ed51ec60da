// The dashboard's chart kinds on top of uPlot: lines over a numeric x, a histogram of f, bars
// with error bars over categories (the paper's figures), and per-category grouped bars.
import { useMemo } from "preact/hooks";
import type uPlot from "uplot";
import uPlotLib from "uplot";
import { histogramSeries, PALETTE, type Spread, whisker } from "../../lib/charts";
import { UPlotChart } from "./UPlotChart";

const AXIS = { stroke: "#5b6675", grid: { stroke: "#eceff3" }, ticks: { stroke: "#d8dde4" } };

export function ChartCard(props: { title: string; caption?: string; children: preact.ComponentChildren }) {
  return (
    <figure class="chart-card" style={{ margin: 0 }}>
      <h3>{props.title}</h3>
      {props.caption && <p class="chart-caption">{props.caption}</p>}
      {props.children}
    </figure>
  );
}

export interface Line {
  label: string;
  values: (number | null)[];
  color?: string;
  dash?: boolean;
  points?: boolean;
  /** Plot against a second y axis on the right, labelled `y2Label`. */
  right?: boolean;
}

interface LineProps {
  x: number[];
  lines: Line[];
  xLabel: string;
  yLabel: string;
  label: string;
  height?: number;
  yRange?: [number, number];
  /** Formats x values on the axis (e.g. seconds, dates). */
  xFormat?: (v: number) => string;
  /** Bars instead of lines. */
  bars?: boolean;
  /** Names of categorical x values: x is then 0..n-1, one tick per category. */
  categories?: string[];
  y2Label?: string;
}

export function LineChart({
  x,
  lines,
  xLabel,
  yLabel,
  label,
  height,
  yRange,
  xFormat: fmt,
  bars,
  categories,
  y2Label,
}: LineProps) {
  const xFormat = categories ? (v: number) => categories[v] ?? "" : fmt;
  const options = useMemo<Omit<uPlot.Options, "width" | "height">>(
    () => ({
      scales: {
        x: categories ? { time: false, range: [-0.5, Math.max(0.5, x.length - 0.5)] } : { time: false },
        y: yRange ? { range: yRange } : bars ? { range: (_u, _min, max) => [0, Math.max(1, max * 1.1)] } : {},
      },
      legend: { live: false },
      cursor: { drag: { x: !categories, y: false } },
      axes: [
        {
          ...AXIS,
          label: xLabel,
          ...(categories ? { splits: () => x.map((_, i) => i), grid: { show: false } } : {}),
          ...(xFormat ? { values: (_u: uPlot, vals: number[]) => vals.map((v) => xFormat(v)) } : {}),
        },
        { ...AXIS, label: yLabel, size: 56 },
        ...(lines.some((l) => l.right)
          ? [{ ...AXIS, label: y2Label, scale: "y2", side: 1, size: 56, grid: { show: false } }]
          : []),
      ],
      series: [
        {
          label: xLabel,
          value: (_u, v) => (v === null ? "–" : xFormat ? xFormat(v) : String(+v.toFixed(3))),
        },
        ...lines.map((l, i) => ({
          label: l.label,
          scale: l.right ? "y2" : "y",
          stroke: l.color ?? PALETTE[i % PALETTE.length],
          fill: bars ? `${l.color ?? PALETTE[i % PALETTE.length]}cc` : undefined,
          width: bars ? 0 : 1.75,
          dash: l.dash ? [6, 4] : undefined,
          spanGaps: true,
          points: { show: l.points ?? false, size: 6 },
          paths: bars ? uPlotLib.paths.bars!({ size: [0.8, 40] }) : undefined,
          value: (_u: uPlot, v: number | null) => (v === null ? "–" : String(+v.toFixed(3))),
        })),
      ],
    }),
    [x, lines, xLabel, yLabel, yRange, fmt, bars, categories, y2Label],
  );
  const data = useMemo(() => [x, ...lines.map((l) => l.values)] as uPlot.AlignedData, [x, lines]);
  return <UPlotChart options={options} data={data} height={height} label={label} />;
}

/** Histogram of feedback f over [-1, 1]: negative bins red, positive bins green. */
export function FeedbackHistogram({
  edges,
  counts,
  height = 200,
}: {
  edges: number[];
  counts: number[];
  height?: number;
}) {
  const { centers, negative, positive } = useMemo(() => histogramSeries(edges, counts), [edges, counts]);
  const options = useMemo<Omit<uPlot.Options, "width" | "height">>(
    () => ({
      scales: {
        x: { time: false, range: [-1, 1] },
        y: { range: (_u, _min, max) => [0, Math.max(1, max * 1.08)] },
      },
      legend: { show: false },
      cursor: { drag: { x: false, y: false } },
      axes: [
        { ...AXIS, label: "feedback f" },
        { ...AXIS, label: "frames", size: 56 },
      ],
      series: [
        { label: "f", value: (_u, v) => (v === null ? "–" : v.toFixed(2)) },
        {
          label: "negative",
          fill: "#d9534fd9",
          stroke: "#b42318",
          width: 0,
          paths: uPlotLib.paths.bars!({ size: [0.92, 60], align: 0 }),
        },
        {
          label: "positive",
          fill: "#2e9e57d9",
          stroke: "#1f7a3d",
          width: 0,
          paths: uPlotLib.paths.bars!({ size: [0.92, 60], align: 0 }),
        },
      ],
    }),
    [],
  );
  const data = useMemo(
    () => [centers, negative, positive] as uPlot.AlignedData,
    [centers, negative, positive],
  );
  return <UPlotChart options={options} data={data} height={height} label="Histogram of feedback values" />;
}

export interface ErrorBar {
  label: string;
  spread: Spread;
  color?: string;
}

/** Bars of the mean with whiskers (min-max or ± std), one per category, like the paper's figures. */
export function ErrorBarChart({
  bars,
  yLabel,
  label,
  kind = "minmax",
  height = 260,
}: {
  bars: ErrorBar[];
  yLabel: string;
  label: string;
  kind?: "minmax" | "std";
  height?: number;
}) {
  const options = useMemo<Omit<uPlot.Options, "width" | "height">>(() => {
    const ends = bars.map((b) => whisker(b.spread, kind));
    const top = Math.max(1, ...ends.map((e) => e[1]), ...bars.map((b) => b.spread.mean));
    return {
      scales: { x: { time: false, range: [-0.5, bars.length - 0.5] }, y: { range: [0, top * 1.1] } },
      legend: { show: false },
      cursor: { show: false },
      axes: [
        {
          ...AXIS,
          grid: { show: false },
          splits: () => bars.map((_, i) => i),
          values: (_u, splits) => splits.map((s) => bars[s]?.label ?? ""),
          size: 44,
        },
        { ...AXIS, label: yLabel, size: 56 },
      ],
      series: [
        {},
        {
          label: yLabel,
          stroke: "transparent",
          width: 0,
          paths: uPlotLib.paths.bars!({
            size: [0.55, 90],
            disp: {
              fill: {
                unit: 3,
                values: () => bars.map((b, i) => `${b.color ?? PALETTE[i % PALETTE.length]}d0`),
              },
              stroke: { unit: 3, values: () => bars.map((b, i) => b.color ?? PALETTE[i % PALETTE.length]!) },
            },
          }),
          points: { show: false },
        },
      ],
      hooks: {
        draw: [
          (u: uPlot) => {
            const ctx = u.ctx;
            ctx.save();
            ctx.strokeStyle = "#1c2430";
            ctx.fillStyle = "#1c2430";
            ctx.lineWidth = 1.5 * devicePixelRatio;
            ctx.font = `${12 * devicePixelRatio}px system-ui, sans-serif`;
            ctx.textAlign = "center";
            bars.forEach((b, i) => {
              const [lo, hi] = ends[i]!;
              const x = u.valToPos(i, "x", true);
              const y0 = u.valToPos(lo, "y", true);
              const y1 = u.valToPos(hi, "y", true);
              const cap = 8 * devicePixelRatio;
              ctx.beginPath();
              ctx.moveTo(x, y0);
              ctx.lineTo(x, y1);
              ctx.moveTo(x - cap, y0);
              ctx.lineTo(x + cap, y0);
              ctx.moveTo(x - cap, y1);
              ctx.lineTo(x + cap, y1);
              ctx.stroke();
              ctx.fillText(
                b.spread.mean.toFixed(1),
                x + cap + 4 * devicePixelRatio + ctx.measureText(b.spread.mean.toFixed(1)).width / 2,
                Math.min(y1, u.valToPos(b.spread.mean, "y", true)) + 4 * devicePixelRatio,
              );
            });
            ctx.restore();
          },
        ],
      },
    };
  }, [bars, yLabel, kind]);
  const data = useMemo(
    () => [bars.map((_, i) => i), bars.map((b) => b.spread.mean)] as uPlot.AlignedData,
    [bars],
  );
  return <UPlotChart options={options} data={data} height={height} label={label} />;
}

/** Horizontal bars as plain HTML: long names stay readable, values sit beside the bars. */
export function HBarList({
  items,
  unit,
  label,
}: {
  items: { label: string; value: number; color?: string }[];
  unit: string;
  label: string;
}) {
  const max = Math.max(1e-9, ...items.map((i) => i.value));
  return (
    <ul class="hbars" aria-label={label}>
      {items.map((i, k) => (
        <li key={i.label}>
          <span class="hbars__label">{i.label}</span>
          <span class="hbars__track">
            <span
              style={{
                width: `${(i.value / max) * 100}%`,
                background: i.color ?? PALETTE[k % PALETTE.length],
              }}
            />
          </span>
          <span class="hbars__value">
            {i.value.toFixed(1)} {unit}
          </span>
        </li>
      ))}
    </ul>
  );
}
