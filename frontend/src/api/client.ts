// The typed API client. Every request in the app goes through `api`, so the
// CSRF header and the 401/403 handling live in one place (middleware.ts). The paths are
// written only in the resource modules beside this one (drives.ts, jobs.ts, ...: one per
// resource, typed from schema.d.ts); components call those (src/architecture.test.ts checks).
import createClient from "openapi-fetch";
import { createAuthMiddleware } from "./middleware";
import type { components, paths } from "./schema";

export type UserPublic = components["schemas"]["UserPublic"];
export type Health = components["schemas"]["HealthPublic"];

export const api = createClient<paths>({ baseUrl: "", credentials: "same-origin" });

/** Where the API's paths start (the router never sends a login back into the API). */
export const API_PREFIX = "/api/";

type Operation<P extends keyof paths, M extends keyof paths[P]> = paths[P][M];
/** An operation's query parameters, e.g. QueryOf<"/api/jobs", "get">. */
export type QueryOf<P extends keyof paths, M extends keyof paths[P]> =
  Operation<P, M> extends { parameters: { query?: infer Q } } ? NonNullable<Q> : never;
/** An operation's JSON body, e.g. BodyOf<"/api/jobs", "post">. */
export type BodyOf<P extends keyof paths, M extends keyof paths[P]> =
  Operation<P, M> extends { requestBody?: { content: { "application/json": infer B } } } ? B : never;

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
