// The backend's error body: {"error": {"code", "message", "details"}}.
import type { components } from "./schema";

export type ApiError = components["schemas"]["ErrorResponse"];

/** A message a person can read, from whatever an API call returned as its error. */
export function errorMessage(error: unknown, fallback = "Something went wrong"): string {
  if (error && typeof error === "object" && "error" in error) {
    const body = (error as { error?: { message?: unknown } }).error;
    if (body && typeof body.message === "string" && body.message) return body.message;
  }
  if (error instanceof Error && error.message) return error.message;
  return fallback;
}
