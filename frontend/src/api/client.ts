// The typed API client. Every request in the app goes through `api`, so the
// CSRF header and the 401/403 handling live in one place (middleware.ts).
import createClient from "openapi-fetch";
import { createAuthMiddleware } from "./middleware";
import type { components, paths } from "./schema";

export type UserPublic = components["schemas"]["UserPublic"];
export type Health = components["schemas"]["Health"];

export const api = createClient<paths>({ baseUrl: "", credentials: "same-origin" });

type AuthErrorListener = (status: 401 | 403) => void;
const listeners = new Set<AuthErrorListener>();

/** Subscribe to 401/403 answers (the session provider sends the user to the login page). */
export function onAuthError(listener: AuthErrorListener): () => void {
  listeners.add(listener);
  return () => listeners.delete(listener);
}

api.use(
  createAuthMiddleware({
    getCookies: () => document.cookie,
    onAuthError: (status) => listeners.forEach((listener) => listener(status)),
  }),
);
