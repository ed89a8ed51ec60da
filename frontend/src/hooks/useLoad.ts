import { useCallback, useEffect, useRef, useState } from "preact/hooks";
import { errorMessage } from "../api/errors";

export interface Loaded<T> {
  data: T | null;
  error: string | null;
  loading: boolean;
  reload: () => Promise<void>;
}

/** Runs an API call on mount and whenever `deps` change; `pollMs` repeats it while mounted. */
export function useLoad<T>(
  call: () => Promise<{ data?: T; error?: unknown }>,
  deps: unknown[],
  pollMs?: number | null,
): Loaded<T> {
  const [data, setData] = useState<T | null>(null);
  const [error, setError] = useState<string | null>(null);
  const [loading, setLoading] = useState(true);
  const latest = useRef(0);
  const run = useCallback(call, deps);

  const reload = useCallback(async () => {
    const ticket = ++latest.current;
    try {
      const result = await run();
      if (ticket !== latest.current) return;
      if (result.data !== undefined) {
        setData(result.data);
        setError(null);
      } else if (result.error === undefined) {
        // Nothing to load (no project, no snapshot yet): an empty state, not an error.
        setData(null);
        setError(null);
      } else setError(errorMessage(result.error));
    } catch (exc) {
      if (ticket === latest.current) setError(errorMessage(exc, "The API cannot be reached."));
    } finally {
      if (ticket === latest.current) setLoading(false);
    }
  }, [run]);

  useEffect(() => {
    setLoading(true);
    void reload();
    if (!pollMs) return;
    const timer = window.setInterval(() => void reload(), pollMs);
    return () => window.clearInterval(timer);
  }, [reload, pollMs]);

  return { data, error, loading, reload };
}
