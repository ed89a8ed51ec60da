// A drive-along whose socket drops reconnects to the same session (backend/services/drive_parking.py).

/** A drive-along session's reconnection state: its token (from the hello), how long the server
 * keeps it after a drop, since when it is lost (null while connected), tries so far. */
export interface Resume {
  token: string;
  resumeS: number;
  lostAt: number | null;
  tries: number;
}

/** What to do when the socket closes: try again in `retryMs`, or stop (`resumeFailed`: a
 * session that was being resumed is gone; what was driven was saved by the server). */
export type AfterClose = { retryMs: number; tries: number } | { retryMs: null; resumeFailed: boolean };

/** Milliseconds before reconnection try `n` (1, 2, ...): quick at first, at most 4 s apart. */
export function retryDelay(n: number): number {
  return Math.min(4000, 250 * 2 ** (n - 1));
}

/**
 * After the socket closed with `code` at time `now` (ms): a drop (any code below 4000, which are
 * the server's refusals, 4000 + HTTP status) is tried again while the server keeps the session;
 * so is a 4409 on a reconnection (the server still holds the old connection, not yet timed out).
 * Updates `r` (when it was lost, the tries).
 */
export function afterClose(r: Resume | null, code: number, now: number): AfterClose {
  const resuming = r !== null && r.lostAt !== null;
  const lost = code < 4000 || (resuming && code === 4409);
  if (r && lost && r.resumeS > 0) {
    r.lostAt ??= now;
    if (now - r.lostAt < r.resumeS * 1000) {
      r.tries += 1;
      return { retryMs: retryDelay(r.tries), tries: r.tries };
    }
  }
  return { retryMs: null, resumeFailed: resuming };
}
