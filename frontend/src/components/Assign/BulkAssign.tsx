import { useState } from "preact/hooks";
import { projectsApi } from "../../api/projects";
import { errorMessage } from "../../api/errors";
import type { components } from "../../api/schema";
import { Status } from "../Dashboard/project";
import { useLoad } from "../../hooks/useLoad";

type Drive = components["schemas"]["DrivePublic"];

/**
 * Assign many drives to many annotators at once: each drive to k of them (k = 2 or more
 * gives an overlap, so their agreement can be measured), balanced by the minutes each
 * still has to label.
 */
export function BulkAssign({ projectId, drives }: { projectId: number; drives: Drive[] }) {
  const members = useLoad(() => projectsApi.members(projectId), [projectId]);
  const people = (members.data?.items ?? []).filter((m) => m.role === "annotator" || m.role === "admin");
  const [pickedDrives, setPickedDrives] = useState<number[]>([]);
  const [pickedPeople, setPickedPeople] = useState<number[]>([]);
  const [k, setK] = useState("1");
  const [busy, setBusy] = useState(false);
  const [result, setResult] = useState<{ text: string; bad: boolean } | null>(null);
  const live = drives.filter((d) => !d.deleted_at);
  const flip = (list: number[], id: number) =>
    list.includes(id) ? list.filter((x) => x !== id) : [...list, id];

  const submit = async (e: Event) => {
    e.preventDefault();
    setBusy(true);
    setResult(null);
    const r = await projectsApi.assign(projectId, {
      drive_ids: pickedDrives,
      user_ids: pickedPeople,
      k: Number(k),
    });
    setBusy(false);
    if (!r.data) {
      setResult({ text: errorMessage(r.error, "The drives could not be assigned."), bad: true });
      return;
    }
    const per = new Map<string, number>();
    for (const a of r.data.created) per.set(a.username, (per.get(a.username) ?? 0) + 1);
    const who = [...per].map(([u, n]) => `${u} ${n}`).join(", ");
    setResult({
      text: `${r.data.created.length} assignment${r.data.created.length === 1 ? "" : "s"} made${who ? ` (${who})` : ""}; ${r.data.kept} drive${r.data.kept === 1 ? "" : "s"} already had ${k}.`,
      bad: false,
    });
  };

  return (
    <form class="card" aria-label="Assign drives" onSubmit={submit}>
      <h2>Assign drives</h2>
      <p class="muted">
        Each selected drive goes to k of the selected annotators, longest drive first to whoever has the
        fewest minutes left to label.
      </p>
      <Status loading={members.loading} error={members.error} />
      <div class="grid-2">
        <fieldset class="fieldset">
          <legend>
            Drives ({pickedDrives.length} of {live.length}){" "}
            <button
              type="button"
              class="linkish"
              onClick={() =>
                setPickedDrives(pickedDrives.length === live.length ? [] : live.map((d) => d.id))
              }
            >
              {pickedDrives.length === live.length ? "none" : "all"}
            </button>
          </legend>
          <div class="drive-list" role="group" aria-label="Drives to assign">
            {live.map((d) => (
              <label key={d.id} class="field field--check">
                <input
                  type="checkbox"
                  checked={pickedDrives.includes(d.id)}
                  onChange={() => setPickedDrives(flip(pickedDrives, d.id))}
                />
                {d.name} <span class="muted">({(d.duration_s / 60).toFixed(1)} min)</span>
              </label>
            ))}
          </div>
        </fieldset>
        <fieldset class="fieldset">
          <legend>Annotators ({pickedPeople.length})</legend>
          <div class="drive-list" role="group" aria-label="Annotators to assign">
            {people.map((m) => (
              <label key={m.user_id} class="field field--check">
                <input
                  type="checkbox"
                  checked={pickedPeople.includes(m.user_id)}
                  onChange={() => setPickedPeople(flip(pickedPeople, m.user_id))}
                />
                {m.username}
              </label>
            ))}
            {!members.loading && !people.length && (
              <span class="muted">No annotators in this project yet: add members on the Admin page.</span>
            )}
          </div>
        </fieldset>
      </div>
      <div class="form-actions">
        <label class="field field--inline">
          Annotators per drive (k)
          <input
            type="number"
            min="1"
            max={Math.max(1, pickedPeople.length)}
            value={k}
            onInput={(e) => setK((e.target as HTMLInputElement).value)}
          />
        </label>
        <button
          type="submit"
          class="button"
          disabled={busy || !pickedDrives.length || !pickedPeople.length || Number(k) < 1}
        >
          {busy ? "Assigning…" : "Assign"}
        </button>
        {result && (
          <p
            role={result.bad ? "alert" : "status"}
            aria-label="Assignment result"
            class={result.bad ? "error" : "muted"}
          >
            {result.text}
          </p>
        )}
      </div>
    </form>
  );
}
