import { useState } from "preact/hooks";
import type { DrivePublic } from "../../lib/drives/upload";
import { Status } from "../Dashboard/project";
import type { Loaded } from "../../hooks/useLoad";
import { Link } from "../Link/Link";
import { deleteDrive, restoreDrive } from "./api";
import { isSimulated, labelWithSyntheticDriver } from "./synthetic";

function duration(s: number): string {
  const m = Math.floor(s / 60);
  return m ? `${m} min ${Math.round(s - m * 60)} s` : `${s.toFixed(1)} s`;
}

/** The project's drives; delete (soft when labeled) and, for admins, restore. */
export function DriveList({
  list,
  canRestore,
}: {
  list: Loaded<{ items: DrivePublic[] }>;
  canRestore: boolean;
}) {
  const [note, setNote] = useState<string | null>(null);
  const [failure, setFailure] = useState<string | null>(null);
  const items = [...(list.data?.items ?? [])].reverse();

  const act = async (what: () => Promise<string>) => {
    setFailure(null);
    try {
      setNote(await what());
    } catch (e) {
      setNote(null);
      setFailure(e instanceof Error ? e.message : String(e));
    }
    await list.reload();
  };

  const remove = (d: DrivePublic) => {
    if (
      !window.confirm(
        `Delete “${d.name}”? A drive with labels can be restored by an admin; one without is removed.`,
      )
    )
      return;
    void act(async () =>
      (await deleteDrive(d.id)) === "soft"
        ? `“${d.name}” deleted (it has labels: an admin can restore it).`
        : `“${d.name}” removed (it had no labels).`,
    );
  };
  const restore = (d: DrivePublic) => void act(async () => `“${(await restoreDrive(d.id)).name}” restored.`);
  const synthetic = (d: DrivePublic) =>
    void act(
      async () =>
        `“${d.name}” labeled by the synthetic backseat driver (pass ${(await labelWithSyntheticDriver(d.id)).id}).`,
    );

  return (
    <section class="section" aria-labelledby="drives-title">
      <div class="section-head">
        <h2 id="drives-title">Drives</h2>
        {note && (
          <span role="status" class="muted">
            {note}
          </span>
        )}
        {failure && (
          <span role="alert" class="error">
            {failure}
          </span>
        )}
      </div>
      <Status loading={list.loading && !list.data} error={list.error} />
      <div class="table-wrap">
        <table class="table" aria-label="Drives">
          <thead>
            <tr>
              <th scope="col">Name</th>
              <th scope="col">Format</th>
              <th
                scope="col"
                class="num"
                title="0: demonstrations and imports; k: rollouts of round k's model"
              >
                Round
              </th>
              <th scope="col" class="num">
                Frames
              </th>
              <th scope="col" class="num">
                Duration
              </th>
              <th scope="col" class="num">
                θ max
              </th>
              <th scope="col">Images</th>
              <th scope="col">Uploaded</th>
              <th scope="col">Status</th>
              <th scope="col" class="actions" />
            </tr>
          </thead>
          <tbody>
            {items.map((d) => (
              <tr key={d.id} class={d.deleted_at ? "drive--deleted" : undefined}>
                <th scope="row">{d.deleted_at ? d.name : <Link href={`/label/${d.id}`}>{d.name}</Link>}</th>
                <td>{d.source_format}</td>
                <td class="num">{d.round}</td>
                <td class="num">{d.n_frames.toLocaleString()}</td>
                <td class="num">{duration(d.duration_s)}</td>
                <td class="num">{d.theta_max_deg}°</td>
                <td>{d.has_images ? "yes" : "telemetry only"}</td>
                <td>{new Date(d.created_at).toLocaleString()}</td>
                <td>
                  {d.deleted_at ? (
                    <span class="badge badge--cancelled">deleted</span>
                  ) : (
                    <span class="badge badge--succeeded">active</span>
                  )}
                </td>
                <td class="actions">
                  {d.deleted_at
                    ? canRestore && (
                        <button
                          type="button"
                          class="button button--small"
                          aria-label={`Restore ${d.name}`}
                          onClick={() => restore(d)}
                        >
                          Restore
                        </button>
                      )
                    : canRestore && (
                        <>
                          {isSimulated(d) && (
                            <button
                              type="button"
                              class="button button--small button--quiet"
                              aria-label={`Synthetic labels for ${d.name}`}
                              onClick={() => synthetic(d)}
                            >
                              Synthetic labels
                            </button>
                          )}
                          <button
                            type="button"
                            class="button button--small button--danger button--quiet"
                            aria-label={`Delete ${d.name}`}
                            onClick={() => remove(d)}
                          >
                            Delete
                          </button>
                        </>
                      )}
                </td>
              </tr>
            ))}
            {!items.length && !list.loading && (
              <tr>
                <td colSpan={10} class="empty">
                  No drives in this project yet.
                </td>
              </tr>
            )}
          </tbody>
        </table>
      </div>
    </section>
  );
}
