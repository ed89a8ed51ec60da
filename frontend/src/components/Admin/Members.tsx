import { useState } from "preact/hooks";
import { type UserPublic } from "../../api/client";
import { drivesApi } from "../../api/drives";
import { projectsApi } from "../../api/projects";
import { errorMessage } from "../../api/errors";
import { Status } from "../Dashboard/project";
import { useLoad } from "../../hooks/useLoad";

type Role = UserPublic["role"];

/** Who is in the project with which role, and which drives each annotator is assigned. */
export function Members({ projectId, users }: { projectId: number; users: UserPublic[] }) {
  const members = useLoad(() => projectsApi.members(projectId), [projectId]);
  const drives = useLoad(() => drivesApi.list(projectId), [projectId]);
  const [userId, setUserId] = useState<number | null>(null);
  const [role, setRole] = useState<Role>("annotator");
  const [driveId, setDriveId] = useState<number | null>(null);
  const [assignee, setAssignee] = useState<number | null>(null);
  const [failure, setFailure] = useState<string | null>(null);
  const drive = driveId ?? drives.data?.items[0]?.id ?? null;
  const assignments = useLoad(
    async () => (drive ? drivesApi.assignments(drive) : { data: undefined, error: undefined }),
    [drive],
  );
  const memberList = members.data?.items ?? [];
  const outside = users.filter((u) => !memberList.some((m) => m.user_id === u.id) && u.is_active);
  const addId = userId ?? outside[0]?.id ?? null;
  const assignId = assignee ?? memberList.find((m) => m.role !== "viewer")?.user_id ?? null;

  const upsert = async (uid: number, r: Role) => {
    const { error } = await projectsApi.setMember(projectId, { user_id: uid, role: r });
    setFailure(error ? errorMessage(error) : null);
    void members.reload();
  };
  const remove = async (uid: number) => {
    const { error } = await projectsApi.removeMember(projectId, uid);
    setFailure(error ? errorMessage(error) : null);
    void members.reload();
  };
  const assign = async () => {
    if (!drive || !assignId) return;
    const { error } = await drivesApi.assign(drive, assignId);
    setFailure(error ? errorMessage(error) : null);
    void assignments.reload();
  };
  const unassign = async (uid: number) => {
    if (!drive) return;
    const { error } = await drivesApi.unassign(drive, uid);
    setFailure(error ? errorMessage(error) : null);
    void assignments.reload();
  };

  return (
    <section class="card" aria-labelledby="members-title">
      <h2 id="members-title">Project members</h2>
      <Status loading={members.loading && !members.data} error={members.error} />
      <table class="table" aria-label="Members">
        <thead>
          <tr>
            <th scope="col">Member</th>
            <th scope="col">Role in project</th>
            <th scope="col" class="actions" />
          </tr>
        </thead>
        <tbody>
          {memberList.map((m) => (
            <tr key={m.user_id}>
              <th scope="row">{m.username}</th>
              <td>
                <select
                  aria-label={`Project role of ${m.username}`}
                  value={m.role}
                  onChange={(e) => void upsert(m.user_id, (e.target as HTMLSelectElement).value as Role)}
                >
                  <option>admin</option>
                  <option>annotator</option>
                  <option>viewer</option>
                </select>
              </td>
              <td class="actions">
                <button
                  type="button"
                  class="button button--quiet button--small"
                  onClick={() => void remove(m.user_id)}
                >
                  Remove
                </button>
              </td>
            </tr>
          ))}
          {!memberList.length && (
            <tr>
              <td colSpan={3} class="empty">
                No members yet (admins see every project).
              </td>
            </tr>
          )}
        </tbody>
      </table>
      <div class="form-actions">
        <label class="field">
          Add user
          <select
            value={addId ?? ""}
            onChange={(e) => setUserId(Number((e.target as HTMLSelectElement).value))}
          >
            {outside.map((u) => (
              <option key={u.id} value={u.id}>
                {u.username}
              </option>
            ))}
          </select>
        </label>
        <label class="field">
          as
          <select value={role} onChange={(e) => setRole((e.target as HTMLSelectElement).value as Role)}>
            <option>annotator</option>
            <option>viewer</option>
            <option>admin</option>
          </select>
        </label>
        <button
          type="button"
          class="button"
          style={{ alignSelf: "flex-end" }}
          disabled={!addId}
          onClick={() => addId && void upsert(addId, role)}
        >
          Add member
        </button>
      </div>

      <h2 style={{ marginTop: "1.4rem" }}>Drive assignments</h2>
      <div class="form-actions" style={{ marginTop: "0.4rem" }}>
        <label class="field">
          Drive
          <select
            value={drive ?? ""}
            onChange={(e) => setDriveId(Number((e.target as HTMLSelectElement).value))}
          >
            {(drives.data?.items ?? []).map((d) => (
              <option key={d.id} value={d.id}>
                {d.name}
              </option>
            ))}
          </select>
        </label>
        <label class="field">
          Annotator
          <select
            value={assignId ?? ""}
            onChange={(e) => setAssignee(Number((e.target as HTMLSelectElement).value))}
          >
            {memberList
              .filter((m) => m.role !== "viewer")
              .map((m) => (
                <option key={m.user_id} value={m.user_id}>
                  {m.username}
                </option>
              ))}
          </select>
        </label>
        <button
          type="button"
          class="button"
          style={{ alignSelf: "flex-end" }}
          disabled={!drive || !assignId}
          onClick={() => void assign()}
        >
          Assign
        </button>
      </div>
      <ul aria-label="Assigned annotators" style={{ margin: "0.6rem 0 0", paddingLeft: "1.1rem" }}>
        {(assignments.data?.items ?? []).map((a) => (
          <li key={a.user_id}>
            {a.username} <span class="muted">since {new Date(a.assigned_at).toLocaleDateString()}</span>{" "}
            <button
              type="button"
              class="button button--quiet button--small"
              onClick={() => void unassign(a.user_id)}
              aria-label={`Unassign ${a.username}`}
            >
              Unassign
            </button>
          </li>
        ))}
        {drive && assignments.data && !assignments.data.items.length && (
          <li class="muted">Nobody is assigned this drive.</li>
        )}
      </ul>
      {failure && (
        <p role="alert" class="error">
          {failure}
        </p>
      )}
    </section>
  );
}
