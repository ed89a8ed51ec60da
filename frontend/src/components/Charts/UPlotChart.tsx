import { useEffect, useRef } from "preact/hooks";
import uPlot from "uplot";
import "uplot/dist/uPlot.min.css";
import "./charts.css";

interface Props {
  /** Everything but the size: rebuilt whenever `data` or `deps` change. */
  options: Omit<uPlot.Options, "width" | "height">;
  data: uPlot.AlignedData;
  height?: number;
  /** What the picture shows, for screen readers (the chart itself is a canvas). */
  label: string;
}

/** A uPlot chart that fills its container's width and follows it when it resizes. */
export function UPlotChart({ options, data, height = 220, label }: Props) {
  const host = useRef<HTMLDivElement>(null);
  const plot = useRef<uPlot | null>(null);

  useEffect(() => {
    const el = host.current;
    if (!el) return;
    const width = Math.max(200, el.clientWidth);
    plot.current = new uPlot({ ...options, width, height }, data, el);
    const observer = new ResizeObserver(() => {
      const w = Math.max(200, el.clientWidth);
      if (plot.current && Math.abs(plot.current.width - w) > 1) plot.current.setSize({ width: w, height });
    });
    observer.observe(el);
    return () => {
      observer.disconnect();
      plot.current?.destroy();
      plot.current = null;
    };
  }, [options, data, height]);

  return <div class="chart" ref={host} role="img" aria-label={label} />;
}
