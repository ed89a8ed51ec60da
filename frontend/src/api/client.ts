// The typed API client. Every request in the app goes through `api`, so the
// CSRF header and the 401/403 handling live in one place (middleware.ts).
import createClient from "openapi-fetch";
import { createAuthMiddleware } from "./middleware";
import type { components, paths } from "./schema";

export type UserPublic = components["schemas"]["UserPublic"];
export type Health = components["schemas"]["HealthPublic"];

export const api = createClient<paths>({ baseUrl: "", credentials: "same-origin" });

type Listener = () => void;
const listeners = new Set<Listener>();

/** Subscribe to "log in again" (see middleware.ts); the session provider shows the login page. */
export function onSessionLost(listener: Listener): () => void {
  listeners.add(listener);
  return () => listeners.delete(listener);
}

api.use(
  createAuthMiddleware({
    getCookies: () => document.cookie,
    onSessionLost: () => listeners.forEach((listener) => listener()),
  }),
);
