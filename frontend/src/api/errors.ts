// The backend's error body (backend/errors.py). Written by hand because the
// OpenAPI document does not declare it yet; 422 bodies have the same shape.
export interface ApiError {
  error: { code: string; message: string; details: Record<string, unknown>[] };
}

/** The error code of an API error body, or null if `body` is not one. */
export function errorCode(body: unknown): string | null {
  if (body && typeof body === "object" && "error" in body) {
    const inner = (body as { error?: { code?: unknown } }).error;
    if (inner && typeof inner.code === "string") return inner.code;
  }
  return null;
}

/** The browser's words for a request that got no answer, in every engine. */
const NETWORK =
  /^(Failed to fetch|NetworkError when attempting to fetch resource\.?|Load failed|Network request failed)$/i;

/** "no connection to the server" for a fetch that got no answer (the browser's raw "Failed to fetch"), else the message. */
export function readableError(e: unknown): string {
  const m = e instanceof Error ? e.message : String(e);
  return NETWORK.test(m.trim()) ? "no connection to the server" : m;
}

/** A message a person can read, from whatever an API call returned as its error. */
export function errorMessage(error: unknown, fallback = "Something went wrong"): string {
  if (error && typeof error === "object" && "error" in error) {
    const body = (error as { error?: { message?: unknown } }).error;
    if (body && typeof body.message === "string" && body.message) return body.message;
  }
  if (error instanceof Error && error.message) return readableError(error);
  return fallback;
}
