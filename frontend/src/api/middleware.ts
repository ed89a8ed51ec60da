// The one place that knows how the browser authenticates against the API:
// the session is an http-only cookie the browser sends by itself, and every
// unsafe request echoes the readable CSRF cookie in a header (double submit).
// Nothing is kept in localStorage.
import type { Middleware } from "openapi-fetch";
import { errorCode } from "./errors";

export const CSRF_COOKIE = "backseat_csrf";
export const CSRF_HEADER = "X-CSRF-Token";

const UNSAFE_METHODS = new Set(["POST", "PUT", "PATCH", "DELETE"]);

// A 401 from these means "wrong credentials", which the login form shows itself.
const NO_REDIRECT_PATHS = new Set(["/api/auth/login"]);

/** The value of cookie `name` in a `document.cookie` string, or null. */
export function readCookie(cookies: string, name: string): string | null {
  for (const part of cookies.split(";")) {
    const eq = part.indexOf("=");
    if (eq < 0) continue;
    if (part.slice(0, eq).trim() === name) {
      return decodeURIComponent(part.slice(eq + 1).trim());
    }
  }
  return null;
}

export interface AuthMiddlewareOptions {
  /** Returns the current cookie string (document.cookie in the browser). */
  getCookies: () => string;
  /**
   * Called when the browser has to log in again: a 401 (no, expired or revoked
   * session) or a 403 `csrf_failed` (the CSRF cookie is gone, so every write
   * would fail). A 403 `forbidden` (the role is too low) keeps the session; the
   * caller shows its message.
   */
  onSessionLost: (status: 401 | 403, request: Request) => void;
}

/** Whether an answer means the session is unusable, from its status and error code. */
export function sessionLost(status: number, code: string | null): boolean {
  return status === 401 || (status === 403 && code === "csrf_failed");
}

export function createAuthMiddleware({ getCookies, onSessionLost }: AuthMiddlewareOptions): Middleware {
  // The session each request went out under (its CSRF cookie, which a login replaces): a
  // 401 that arrives after the user logged in again answers a request of the old session
  // and must not send them back to the login page.
  const sentUnder = new WeakMap<Request, string | null>();
  return {
    onRequest({ request }) {
      const token = readCookie(getCookies(), CSRF_COOKIE);
      sentUnder.set(request, token);
      if (!UNSAFE_METHODS.has(request.method.toUpperCase())) return undefined;
      if (token !== null) request.headers.set(CSRF_HEADER, token);
      return request;
    },
    async onResponse({ request, response }) {
      if (response.status !== 401 && response.status !== 403) return undefined;
      if (NO_REDIRECT_PATHS.has(new URL(request.url).pathname)) return undefined;
      const now = readCookie(getCookies(), CSRF_COOKIE);
      if (sentUnder.has(request) && now !== null && sentUnder.get(request) !== now) return undefined;
      let code: string | null = null;
      try {
        code = errorCode(await response.clone().json());
      } catch {
        // not a JSON error body (a proxy's page, say): judge by the status alone
      }
      if (sessionLost(response.status, code)) onSessionLost(response.status, request);
      return undefined;
    },
  };
}
