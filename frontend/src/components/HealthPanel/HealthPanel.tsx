import { useCallback, useEffect, useState } from "preact/hooks";
import { type Health } from "../../api/client";
import { healthApi } from "../../api/health";
import { errorMessage } from "../../api/errors";

const REFRESH_MS = 15_000;

function isHealth(value: unknown): value is Health {
  return !!value && typeof value === "object" && "components" in value && "status" in value;
}

/**
 * /api/health as a table: one row per component (database, broker, storage, workers).
 * `compact` leaves out the detail column (URLs, paths, host names), for the login page.
 */
export function HealthPanel({ compact = false }: { compact?: boolean }) {
  const [health, setHealth] = useState<Health | null>(null);
  const [failure, setFailure] = useState<string | null>(null);

  const load = useCallback(async () => {
    try {
      const { data, error } = await healthApi.get();
      // A degraded service may answer 503 with the same body.
      const body: unknown = data ?? error;
      if (isHealth(body)) {
        setHealth(body);
        setFailure(null);
      } else {
        setFailure(errorMessage(error, "The health check gave no answer."));
      }
    } catch (exc) {
      setFailure(errorMessage(exc, "The API cannot be reached."));
    }
  }, []);

  useEffect(() => {
    void load();
    const timer = window.setInterval(() => void load(), REFRESH_MS);
    return () => window.clearInterval(timer);
  }, [load]);

  return (
    <section class="health" aria-labelledby="health-title">
      <header class="health__header">
        <h2 id="health-title">System health</h2>
        {health && (
          <span class={`badge badge--${health.status === "ok" ? "ok" : "bad"}`} role="status">
            {health.status === "ok" ? "All systems ok" : "Degraded"}
          </span>
        )}
        <button type="button" class="button button--quiet" onClick={() => void load()}>
          Refresh
        </button>
      </header>
      {failure && <p role="alert">{failure}</p>}
      {health && (
        <table>
          <thead>
            <tr>
              <th scope="col">Component</th>
              <th scope="col">Status</th>
              {!compact && <th scope="col">Detail</th>}
            </tr>
          </thead>
          <tbody>
            {Object.entries(health.components).map(([name, component]) => (
              <tr key={name}>
                <th scope="row">{name}</th>
                <td>
                  <span class={`badge badge--${component.ok ? "ok" : "bad"}`}>
                    {component.ok ? "ok" : "down"}
                  </span>
                </td>
                {!compact && <td>{component.detail}</td>}
              </tr>
            ))}
          </tbody>
        </table>
      )}
      {!health && !failure && <p>Checking…</p>}
    </section>
  );
}
