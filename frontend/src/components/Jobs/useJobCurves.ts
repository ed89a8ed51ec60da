// A training job's curves: its metric rows pulled as they come (only the new ones, every
// 1.5 s while `live`) and shaped into the loss and cloning-error charts' lines.
import { useEffect, useMemo, useRef, useState } from "preact/hooks";
import { jobsApi } from "../../api/jobs";
import type { components } from "../../api/schema";
import { curveSeries } from "../../lib/charts";

type Metric = components["schemas"]["JobMetricPublic"];

export function useJobCurves(jobId: number, live: boolean) {
  const [rows, setRows] = useState<Metric[]>([]);
  const lastId = useRef(0);

  useEffect(() => {
    setRows([]);
    lastId.current = 0;
  }, [jobId]);

  useEffect(() => {
    let stop = false;
    const pull = async () => {
      const { data } = await jobsApi.metrics(jobId, { after_id: lastId.current });
      if (stop || !data || !data.items.length) return;
      lastId.current = data.items[data.items.length - 1]!.id;
      setRows((old) => [...old, ...data.items]);
    };
    void pull();
    const timer = live ? window.setInterval(() => void pull(), 1500) : undefined;
    return () => {
      stop = true;
      if (timer) window.clearInterval(timer);
    };
  }, [jobId, live]);

  return useMemo(() => {
    const loss = curveSeries(rows, [
      { key: "train_loss", kind: "step" },
      { key: "val_loss", kind: "epoch" },
    ]);
    const clone = curveSeries(rows, [
      { key: "train_cloning_error_deg", kind: "step" },
      { key: "cloning_error_deg", kind: "epoch" },
    ]);
    return {
      loss: {
        x: loss.steps,
        lines: [
          { label: "train loss", values: loss.series[0]! },
          { label: "validation loss", values: loss.series[1]!, points: true, color: "#d1461d" },
        ],
      },
      clone: {
        x: clone.steps,
        lines: [
          { label: "train (batch)", values: clone.series[0]!, color: "#007d79" },
          { label: "validation", values: clone.series[1]!, points: true, color: "#8a3ffc" },
        ],
      },
    };
  }, [rows]);
}
