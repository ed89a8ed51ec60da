import { useState } from "preact/hooks";
import { type UserPublic } from "../../api/client";
import { usersApi } from "../../api/users";
import { errorMessage } from "../../api/errors";
import { Status } from "../Dashboard/project";
import type { Loaded } from "../../hooks/useLoad";

const ROLES: UserPublic["role"][] = ["admin", "annotator", "viewer"];

/** Accounts: create one, change its role, deactivate or reactivate it. */
export function Users({ users }: { users: Loaded<{ items: UserPublic[] }> }) {
  const [username, setUsername] = useState("");
  const [password, setPassword] = useState("");
  const [role, setRole] = useState<UserPublic["role"]>("annotator");
  const [failure, setFailure] = useState<string | null>(null);

  const create = async (e: Event) => {
    e.preventDefault();
    setFailure(null);
    const { error } = await usersApi.create({ username, password, role });
    if (error) return setFailure(errorMessage(error));
    setUsername("");
    setPassword("");
    void users.reload();
  };
  const update = async (id: number, body: { role?: UserPublic["role"]; is_active?: boolean }) => {
    const { error } = await usersApi.update(id, body);
    setFailure(error ? errorMessage(error) : null);
    void users.reload();
  };

  return (
    <section class="card" aria-labelledby="users-title">
      <h2 id="users-title">Users</h2>
      <p class="muted" style={{ margin: "0.25rem 0 0.6rem" }}>
        Deactivating a user, or giving them a new password, signs them out everywhere and revokes their API
        tokens.
      </p>
      <Status loading={users.loading && !users.data} error={users.error} />
      <table class="table" aria-label="Users">
        <thead>
          <tr>
            <th scope="col">User</th>
            <th scope="col">Role</th>
            <th scope="col">Status</th>
            <th scope="col" class="actions" />
          </tr>
        </thead>
        <tbody>
          {(users.data?.items ?? []).map((u) => (
            <tr key={u.id}>
              <th scope="row">{u.username}</th>
              <td>
                <select
                  aria-label={`Role of ${u.username}`}
                  value={u.role}
                  onChange={(e) =>
                    void update(u.id, { role: (e.target as HTMLSelectElement).value as UserPublic["role"] })
                  }
                >
                  {ROLES.map((r) => (
                    <option key={r}>{r}</option>
                  ))}
                </select>
              </td>
              <td>
                {u.synthetic ? (
                  <span class="badge" title="The synthetic backseat driver's labels; nobody can log in as it">
                    synthetic
                  </span>
                ) : u.imported ? (
                  <span class="badge" title="Holds imported labels; nobody can log in as it">
                    imported labels
                  </span>
                ) : (
                  <span class={`badge badge--${u.is_active ? "ok" : "queued"}`}>
                    {u.is_active ? "active" : "inactive"}
                  </span>
                )}
              </td>
              <td class="actions">
                {u.imported ? (
                  <span class="muted">no login</span>
                ) : (
                  <button
                    type="button"
                    class="button button--quiet button--small"
                    onClick={() => void update(u.id, { is_active: !u.is_active })}
                  >
                    {u.is_active ? "Deactivate" : "Activate"}
                  </button>
                )}
              </td>
            </tr>
          ))}
        </tbody>
      </table>
      <form onSubmit={create} aria-label="New user" class="form-actions">
        <label class="field">
          Username
          <input
            value={username}
            required
            onInput={(e) => setUsername((e.target as HTMLInputElement).value)}
          />
        </label>
        <label class="field">
          Password
          <input
            type="password"
            minLength={8}
            required
            value={password}
            onInput={(e) => setPassword((e.target as HTMLInputElement).value)}
          />
        </label>
        <label class="field">
          Role
          <select
            value={role}
            onChange={(e) => setRole((e.target as HTMLSelectElement).value as UserPublic["role"])}
          >
            {ROLES.map((r) => (
              <option key={r}>{r}</option>
            ))}
          </select>
        </label>
        <button type="submit" class="button" style={{ alignSelf: "flex-end" }}>
          Add user
        </button>
      </form>
      {failure && (
        <p role="alert" class="error">
          {failure}
        </p>
      )}
    </section>
  );
}
