import { useState } from "preact/hooks";
import { tokensApi } from "../../api/users";
import { errorMessage } from "../../api/errors";
import { Status } from "../Dashboard/project";
import { useLoad } from "../../hooks/useLoad";

/** The caller's API tokens for scripts: create (shown once) and revoke. */
export function Tokens() {
  const tokens = useLoad(() => tokensApi.list(), []);
  const [name, setName] = useState("");
  const [days, setDays] = useState("90");
  const [created, setCreated] = useState<string | null>(null);
  const [failure, setFailure] = useState<string | null>(null);

  const create = async (e: Event) => {
    e.preventDefault();
    // Left empty: the server's maximum lifetime (every token expires).
    const { data, error } = await tokensApi.create(days ? { name, expires_in_days: Number(days) } : { name });
    if (error || !data) return setFailure(errorMessage(error));
    setFailure(null);
    setCreated(data.token);
    setName("");
    void tokens.reload();
  };
  const revoke = async (id: number) => {
    const { error } = await tokensApi.remove(id);
    setFailure(error ? errorMessage(error) : null);
    void tokens.reload();
  };

  return (
    <section class="card" aria-labelledby="tokens-title">
      <h2 id="tokens-title">API tokens</h2>
      <p class="muted" style={{ margin: "0.25rem 0 0.6rem" }}>
        For scripts: send <code>Authorization: Bearer bst_…</code>.
      </p>
      <Status loading={tokens.loading && !tokens.data} error={tokens.error} />
      <table class="table" aria-label="API tokens">
        <thead>
          <tr>
            <th scope="col">Name</th>
            <th scope="col">Prefix</th>
            <th scope="col">Expires</th>
            <th scope="col">Last used</th>
            <th scope="col" class="actions" />
          </tr>
        </thead>
        <tbody>
          {(tokens.data?.items ?? []).map((t) => (
            <tr key={t.id}>
              <th scope="row">{t.name}</th>
              <td>
                <code>{t.prefix}…</code>
              </td>
              <td>{new Date(t.expires_at).toLocaleDateString()}</td>
              <td>{t.last_used_at ? new Date(t.last_used_at).toLocaleString() : "–"}</td>
              <td class="actions">
                {t.revoked_at ? (
                  <span class="badge badge--queued">revoked</span>
                ) : (
                  <button
                    type="button"
                    class="button button--danger button--quiet button--small"
                    onClick={() => void revoke(t.id)}
                    aria-label={`Revoke ${t.name}`}
                  >
                    Revoke
                  </button>
                )}
              </td>
            </tr>
          ))}
          {tokens.data && !tokens.data.items.length && (
            <tr>
              <td colSpan={5} class="empty">
                No tokens.
              </td>
            </tr>
          )}
        </tbody>
      </table>
      <form onSubmit={create} aria-label="New API token" class="form-actions">
        <label class="field">
          Token name
          <input
            value={name}
            required
            maxLength={100}
            onInput={(e) => setName((e.target as HTMLInputElement).value)}
          />
        </label>
        <label class="field">
          Expires in (days)
          <input
            type="number"
            min="1"
            value={days}
            placeholder="the maximum"
            onInput={(e) => setDays((e.target as HTMLInputElement).value)}
          />
        </label>
        <button type="submit" class="button" style={{ alignSelf: "flex-end" }}>
          Create token
        </button>
      </form>
      {created && (
        <p class="notice" role="status">
          New token (shown once): <code aria-label="New token">{created}</code>
        </p>
      )}
      {failure && (
        <p role="alert" class="error">
          {failure}
        </p>
      )}
    </section>
  );
}
