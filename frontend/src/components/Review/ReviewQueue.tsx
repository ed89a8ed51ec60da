import { useState } from "preact/hooks";
import { api } from "../../api/client";
import { errorMessage } from "../../api/errors";
import type { components } from "../../api/schema";
import { Status } from "../Dashboard/project";
import { useLoad } from "../../hooks/useLoad";
import { Link } from "../Link/Link";

type Item = components["schemas"]["ReviewItem"];
const FILTERS = [
  ["pending", "To review"],
  ["rejected", "Sent back"],
  ["approved", "Approved"],
  ["all", "All completed"],
] as const;

/** Completed passes of a project: open one on the replay view, approve, or reject with a comment. */
export function ReviewQueue({ projectId }: { projectId: number }) {
  const [filter, setFilter] = useState<(typeof FILTERS)[number][0]>("pending");
  const list = useLoad(
    () =>
      api.GET("/api/projects/{project_id}/reviews", {
        params: { path: { project_id: projectId }, query: { status: filter } },
      }),
    [projectId, filter],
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
  const pct = Math.floor((item.labeled_frames / Math.max(1, item.n_frames)) * 100);
  const send = async (status: "approved" | "rejected") => {
    setBusy(true);
    setError(null);
    const r = await api.POST("/api/passes/{pass_id}/review", {
      params: { path: { pass_id: item.pass_id } },
      body: { status, comment },
    });
    setBusy(false);
    if (r.error) setError(errorMessage(r.error, "Could not save the review."));
    else onDone();
  };
  const who = `${item.username}'s pass ${item.pass_number} of ${item.drive_name}`;
  return (
    <tr>
      <th scope="row">
        <Link href={`/label/${item.drive_id}?review=${encodeURIComponent(item.username)}`}>
          {item.drive_name}
        </Link>
      </th>
      <td>{item.username}</td>
      <td>
        {pct} % ({item.labeled_frames} of {item.n_frames})
      </td>
      <td>{new Date(item.completed_at).toLocaleString()}</td>
      <td>
        {item.review_status && (
          <p class={item.review_status === "approved" ? "badge badge--ok" : "error"}>
            {item.review_status === "approved" ? "Approved" : `Rejected: “${item.review_comment}”`}
          </p>
        )}
        <div class="review-actions">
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
      </td>
    </tr>
  );
}
