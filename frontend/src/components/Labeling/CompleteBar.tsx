import { share } from "../../lib/charts";
import { Link } from "../Link/Link";
import type { Completion } from "./useCompletion";

interface Props {
  completion: Completion;
  ready: boolean;
  labeled: number;
  nFrames: number;
}

/** "Mark labeling complete", the low-coverage question, and where to go next. */
export function CompleteBar({ completion, ready, labeled, nFrames }: Props) {
  const { done, confirmLow, next, markComplete } = completion;
  return (
    <div class="label__complete">
      <button type="button" class="button" disabled={!ready || done.busy} onClick={() => void markComplete()}>
        {done.busy ? "Saving…" : done.at ? "Mark complete again" : "Mark labeling complete"}
      </button>
      {confirmLow && (
        <span role="alertdialog" aria-label="Complete below full coverage" class="confirm">
          Only {share(labeled, nFrames)} of the frames are labeled ({labeled} of {nFrames}). Complete anyway?{" "}
          <button type="button" class="button" onClick={() => void markComplete(true)}>
            Complete anyway
          </button>{" "}
          <button type="button" class="button button--quiet" onClick={completion.keepLabeling}>
            Keep labeling
          </button>
        </span>
      )}
      {done.at && (
        <span role="status" aria-label="Completion" class="badge badge--ok">
          Completed {new Date(done.at).toLocaleString()}
        </span>
      )}
      {!done.at && !done.error && (
        <span class="muted">
          When you are done with this drive: it then counts as labeled in your queue and on the team
          dashboard.
        </span>
      )}
      {done.error && (
        <span role="alert" class="error">
          {done.error}
        </span>
      )}
      {done.at && next && <Link href={`/label/${next.driveId}`}>Next drive: {next.name}</Link>}
      {done.at && <Link href="/label">Back to the queue</Link>}
    </div>
  );
}
