// Retry delays for the sample sender: exponential with full jitter, capped.

export interface BackoffOptions {
  baseMs: number;
  maxMs: number;
  /** In [0, 1]: 0 = exact doubling, 1 = uniformly anywhere in [0, delay] ("full jitter"). */
  jitter: number;
}

export const DEFAULT_BACKOFF: BackoffOptions = { baseMs: 1000, maxMs: 30_000, jitter: 0.5 };

/** Delay before retry number `attempt` (1 = the first retry after one failure). */
export function backoffDelay(
  attempt: number,
  opts: BackoffOptions = DEFAULT_BACKOFF,
  random = Math.random,
): number {
  const n = Math.max(1, Math.floor(attempt));
  const exp = Math.min(opts.maxMs, opts.baseMs * 2 ** (n - 1));
  const j = Math.min(1, Math.max(0, opts.jitter));
  return Math.round(exp * (1 - j * random()));
}
