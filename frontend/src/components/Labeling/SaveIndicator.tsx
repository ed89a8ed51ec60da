import type { SenderStatus } from "../../lib/labeling/sender";

interface Props {
  status: SenderStatus;
  now: number;
}

/** Whether every correction reached the server; "Unsaved" while the buffer waits for a retry. */
export function SaveIndicator({ status, now }: Props) {
  let text: string;
  let cls = "badge";
  if (status.state === "rejected") {
    text = `Not saved: the server refused a batch (${status.reason ?? "unknown"})`;
    cls += " badge--bad";
  } else if (status.state === "unsaved") {
    const wait = status.retryAt ? Math.max(0, Math.ceil((status.retryAt - now) / 1000)) : 0;
    text = `Unsaved: ${status.buffered} samples buffered, retrying in ${wait} s (${status.reason ?? "no answer"})`;
    cls += " badge--bad";
  } else if (status.buffered > 0) {
    text = `Saving ${status.buffered} samples…`;
  } else {
    text = "All corrections saved";
    cls += " badge--ok";
  }
  return (
    <p role="status" aria-label="Save status" class={`save ${cls}`} data-state={status.state}>
      {text}
    </p>
  );
}
