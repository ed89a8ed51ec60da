import { useSyncExternalStore } from "preact/compat";
import { useSecondsLeft } from "../../hooks/useSecondsLeft";
import type { SampleSender, SenderStatus } from "../../lib/labeling/sender";

interface Props {
  sender: SampleSender;
}

const wallNow = () => Date.now(); // the sender's retryAt clock

/**
 * What the save indicator says. "All corrections saved" only once the sender has looked in
 * the buffer and found it empty (state "saved"): before its first flush the buffer may hold
 * the last session's samples, whose count is not known yet.
 */
const samples = (n: number) => `${n} ${n === 1 ? "sample" : "samples"}`;

export function saveText(status: SenderStatus, now: number): { text: string; bad: boolean; ok: boolean } {
  if (status.state === "rejected") {
    return {
      text: `Not saved: the server refused a batch (${status.reason ?? "unknown"})`,
      bad: true,
      ok: false,
    };
  }
  if (status.state === "unsaved") {
    const wait = status.retryAt ? Math.max(0, Math.ceil((status.retryAt - now) / 1000)) : 0;
    const text = `Unsaved: ${samples(status.buffered)} buffered, retrying in ${wait} s (${status.reason ?? "no answer"})`;
    return { text, bad: true, ok: false };
  }
  if (status.state === "saved" && status.buffered === 0)
    return { text: "All corrections saved", bad: false, ok: true };
  if (status.buffered > 0) return { text: `Saving ${samples(status.buffered)}…`, bad: false, ok: false };
  return { text: "Saving…", bad: false, ok: false };
}

/** Whether every correction reached the server; "Unsaved" while the buffer waits for a retry. */
export function SaveIndicator({ sender }: Props) {
  const status = useSyncExternalStore(sender.subscribe, sender.getSnapshot);
  useSecondsLeft(status.state === "unsaved" ? status.retryAt : null, wallNow); // the retry countdown
  const { text, bad, ok } = saveText(status, Date.now());
  const cls = `badge${bad ? " badge--bad" : ""}${ok ? " badge--ok" : ""}`;
  return (
    <p role="status" aria-label="Save status" class={`save ${cls}`} data-state={status.state}>
      {text}
    </p>
  );
}
