import { useState } from "preact/hooks";
import { passesApi } from "../../api/passes";
import { errorMessage } from "../../api/errors";
import type { components } from "../../api/schema";
import { Status } from "../Dashboard/project";
import { useLoad } from "../../hooks/useLoad";
import { share } from "../../lib/charts";
import { Link } from "../Link/Link";

type Item = components["schemas"]["ReviewItem"];
type Event = components["schemas"]["PassHistoryEvent"];
const FILTERS = [
  ["pending", "To review"],
  ["rejected", "Sent back"],
  ["approved", "Approved"],
  ["all", "All completed"],
] as const;

/** Completed passes of a project: open one on the replay view, approve, or reject with a comment. */
export function ReviewQueue({ projectId }: { projectId: number }) {
  const [filter, setFilter] = useState<(typeof FILTERS)[number][0]>("pending");
  // The synthetic backseat driver's passes are not people's work: left out unless asked for.
  const [synthetic, setSynthetic] = useState(false);
  const list = useLoad(
    () => passesApi.reviews(projectId, { status: filter, synthetic }),
    [projectId, filter, synthetic],
  );
  const items = list.data?.items ?? [];
  return (
    <section class="section" aria-labelledby="reviews-title">
      <h2 id="reviews-title">Review queue</h2>
      <div class="tabs" role="group" aria-label="Show">
        {FILTERS.map(([value, text]) => (
          <button
            key={value}
            type="button"
            class={`button${filter === value ? "" : " button--quiet"}`}
            aria-pressed={filter === value}
            onClick={() => setFilter(value)}
          >
            {text}
          </button>
        ))}
        <label class="field field--check">
          <input
            type="checkbox"
            checked={synthetic}
            onChange={(e) => setSynthetic((e.currentTarget as HTMLInputElement).checked)}
          />
          Include the synthetic driver's passes
        </label>
      </div>
      <Status loading={list.loading && !list.data} error={list.error} />
      {list.data && items.length === 0 && (
        <p class="muted">
          {filter === "pending"
            ? "Nothing to review: no annotator has completed a drive since the last review."
            : "None."}
        </p>
      )}
      {items.length > 0 && (
        <table class="table" aria-label="Passes to review">
          <thead>
            <tr>
              <th scope="col">Drive</th>
              <th scope="col">Annotator</th>
              <th scope="col">Labeled</th>
              <th scope="col">Completed</th>
              <th scope="col">Review</th>
            </tr>
          </thead>
          <tbody>
            {items.map((it) => (
              <ReviewRow key={it.pass_id} item={it} onDone={() => void list.reload()} />
            ))}
          </tbody>
        </table>
      )}
    </section>
  );
}

function ReviewRow({ item, onDone }: { item: Item; onDone: () => void }) {
  const [comment, setComment] = useState(item.review_comment);
  const [rejecting, setRejecting] = useState(false);
  const [error, setError] = useState<string | null>(null);
  const [busy, setBusy] = useState(false);
  const send = async (status: "approved" | "rejected") => {
    setBusy(true);
    setError(null);
    const r = await passesApi.review(item.pass_id, { status, comment });
    setBusy(false);
    if (r.error) setError(errorMessage(r.error, "Could not save the review."));
    else onDone();
  };
  const reopen = async () => {
    setBusy(true);
    setError(null);
    const r = await passesApi.reopen(item.pass_id, { comment: "" });
    setBusy(false);
    if (r.error) setError(errorMessage(r.error, "Could not reopen the pass."));
    else onDone();
  };
  const who = `${item.username}'s pass ${item.pass_number} of ${item.drive_name}`;
  const approved = item.review_status === "approved";
  return (
    <tr>
      <th scope="row">
        <Link href={`/label/${item.drive_id}?review=${encodeURIComponent(item.username)}`}>
          {item.drive_name}
        </Link>
      </th>
      <td>
        {item.username}
        {item.synthetic && <span class="badge"> synthetic</span>}
      </td>
      <td>
        {share(item.labeled_frames, item.n_frames)} ({item.labeled_frames} of {item.n_frames})
      </td>
      <td>{new Date(item.completed_at).toLocaleString()}</td>
      <td>
        {item.review_status && (
          <p class={approved ? "badge badge--ok" : "error"}>
            {approved ? "Approved: locked" : `Rejected: “${item.review_comment}”`}
          </p>
        )}
        {!item.review_status && item.reopened && <p class="badge">Reopened after approval</p>}
        <div class="review-actions">
          {approved && (
            <button
              type="button"
              class="button button--quiet"
              disabled={busy}
              aria-label={`Reopen ${who}`}
              title="Unlocks the pass for editing and sends it back to review"
              onClick={() => void reopen()}
            >
              Reopen
            </button>
          )}
          <button
            type="button"
            class="button"
            disabled={busy}
            aria-label={`Approve ${who}`}
            onClick={() => void send("approved")}
          >
            Approve
          </button>
          {!rejecting && (
            <button
              type="button"
              class="button button--quiet"
              disabled={busy}
              aria-label={`Reject ${who}`}
              onClick={() => setRejecting(true)}
            >
              Reject…
            </button>
          )}
        </div>
        {rejecting && (
          <form
            class="review-reject"
            onSubmit={(e) => {
              e.preventDefault();
              void send("rejected");
            }}
          >
            <label>
              What to fix
              <textarea
                required
                rows={2}
                value={comment}
                onInput={(e) => setComment((e.currentTarget as HTMLTextAreaElement).value)}
              />
            </label>
            <button type="submit" class="button" disabled={busy || !comment.trim()}>
              Send back to {item.username}
            </button>
          </form>
        )}
        {error && (
          <p role="alert" class="error">
            {error}
          </p>
        )}
        <History passId={item.pass_id} who={who} />
      </td>
    </tr>
  );
}

/** Who did what to the pass, loaded when opened; changes after its first approval marked. */
function History({ passId, who }: { passId: number; who: string }) {
  const [open, setOpen] = useState(false);
  const history = useLoad(
    async () => (open ? passesApi.history(passId) : { data: undefined, error: undefined }),
    [passId, open],
  );
  return (
    <details class="review-history" onToggle={(e) => setOpen((e.currentTarget as HTMLDetailsElement).open)}>
      <summary aria-label={`History of ${who}`}>History</summary>
      <Status loading={history.loading && !history.data} error={history.error} />
      {history.data && (
        <ol aria-label={`Changes to ${who}`}>
          {history.data.events.map((e, k) => (
            <li key={k} class={e.after_approval ? "review-history__late" : undefined}>
              {new Date(e.at).toLocaleString()}: {e.username} {describe(e)}
              {e.after_approval ? " (after approval)" : ""}
            </li>
          ))}
        </ol>
      )}
    </details>
  );
}

function describe(e: Event): string {
  const note = e.comment ? `: “${e.comment}”` : "";
  switch (e.kind) {
    case "labels":
      return `sent ${e.samples} samples in ${e.batches} batch${e.batches === 1 ? "" : "es"} (pass ${e.pass_number})`;
    case "clear":
    case "revert":
    case "undo": {
      const what = e.kind === "clear" ? "cleared" : e.kind === "revert" ? "reverted" : "undid an edit of";
      return `${what} frames ${e.start}–${e.end} (${e.frames} changed)`;
    }
    default:
      return `${e.kind} the pass${note}`;
  }
}
