import { useEffect, useState } from "preact/hooks";
import { errorMessage } from "../../api/errors";
import { share } from "../../lib/charts";
import type { QueueItem } from "../../lib/labeling/api";
import { labelingApi } from "../../lib/labeling/client";
import { Link } from "../Link/Link";
import { SyntheticBadge } from "../Drives/synthetic";
import { DriveAlongTasks } from "./DriveAlongTasks";

/** The annotator's queue: the drives assigned to them, with how much is labeled, and the
 * drive-along tasks of live rounds. */
export function Queue() {
  const [items, setItems] = useState<QueueItem[] | null>(null);
  const [error, setError] = useState<string | null>(null);

  useEffect(() => {
    labelingApi.queue().then(setItems, (e) => setError(errorMessage(e, "Could not load your queue.")));
  }, []);

  return (
    <section class="page" aria-labelledby="page-title">
      <h1 id="page-title">Label</h1>
      <p>
        Replay a drive and hold the stick toward where the car should steer more. Zero stick: the driver is
        doing fine.
      </p>
      {error && (
        <p role="alert" class="error">
          {error}
        </p>
      )}
      <DriveAlongTasks />
      {!items && !error && <p role="status">Loading your queue…</p>}
      {items && items.length === 0 && (
        <p>No drives are assigned to you yet. An admin assigns drives in a project.</p>
      )}
      {items && items.length > 0 && <NextDrive items={items} />}
      {items && items.length > 0 && (
        <table class="table queue" aria-label="Your labeling queue">
          <thead>
            <tr>
              <th scope="col">Drive</th>
              <th scope="col">Project</th>
              <th scope="col">Length</th>
              <th scope="col">Labeled</th>
              <th scope="col">Status</th>
            </tr>
          </thead>
          <tbody>
            {items.map((item) => (
              <tr key={item.driveId}>
                <th scope="row">
                  <Link href={`/label/${item.driveId}`}>{item.name}</Link>
                </th>
                <td>{item.project}</td>
                <td>
                  {item.durationS.toFixed(1)} s · {item.nFrames} frames
                </td>
                <td>
                  <progress
                    max={Math.max(1, item.nFrames)}
                    value={item.labeledFrames}
                    aria-label={`${item.name} labeled`}
                  />{" "}
                  {share(item.labeledFrames, item.nFrames)} of frames
                  {item.syntheticLabels && (
                    <>
                      {" "}
                      · also labeled by <SyntheticBadge />
                    </>
                  )}
                </td>
                <td>{statusText(item)}</td>
              </tr>
            ))}
          </tbody>
        </table>
      )}
    </section>
  );
}

/** Completion and review, apart from coverage (a drive can be completed at 54 %). */
function statusText(item: QueueItem) {
  if (item.reviewStatus === "rejected") {
    return <span class="error">Sent back: “{item.reviewComment}”</span>;
  }
  if (item.reviewStatus === "approved") return <span class="badge badge--ok">Approved</span>;
  if (item.completed)
    return item.labeledFrames < item.nFrames
      ? "Completed (not every frame labeled) · awaiting review"
      : "Completed · awaiting review";
  return item.labeledFrames > 0 ? "In progress" : "To do";
}

/** The first drive to work on: one sent back by a reviewer, else the first not completed. */
function NextDrive({ items }: { items: QueueItem[] }) {
  const next = items.find((i) => i.reviewStatus === "rejected") ?? items.find((i) => !i.completed);
  if (!next) return <p class="badge badge--ok">Every drive in your queue is completed.</p>;
  return (
    <p>
      <Link class="button" href={`/label/${next.driveId}`}>
        Next drive: {next.name}
      </Link>
    </p>
  );
}
