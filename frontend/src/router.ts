// A small client-side router: the History API and one subscription, so every
// component that calls useLocation() re-renders on navigation. FastAPI serves
// index.html for every non-/api path, so deep links work on reload.
import { useEffect, useState } from "preact/hooks";
import { API_PREFIX } from "./api/client";

export interface Location {
  path: string;
  query: URLSearchParams;
}

type Listener = () => void;
const listeners = new Set<Listener>();

function current(): Location {
  return { path: window.location.pathname, query: new URLSearchParams(window.location.search) };
}

export function navigate(to: string, { replace = false } = {}): void {
  const here = window.location.pathname + window.location.search;
  if (to === here) return;
  if (replace) window.history.replaceState(null, "", to);
  else window.history.pushState(null, "", to);
  listeners.forEach((listener) => listener());
}

if (typeof window !== "undefined") {
  window.addEventListener("popstate", () => listeners.forEach((listener) => listener()));
}

export function useLocation(): Location {
  const [location, setLocation] = useState(current);
  useEffect(() => {
    const listener = () => setLocation(current());
    listeners.add(listener);
    return () => {
      listeners.delete(listener);
    };
  }, []);
  return location;
}

/** Whether `path` is `prefix` or below it ("/jobs/3" is under "/jobs"; "/" only matches "/"). */
export function isUnder(path: string, prefix: string): boolean {
  if (prefix === "/") return path === "/";
  return path === prefix || path.startsWith(prefix.endsWith("/") ? prefix : `${prefix}/`);
}

/** A path to come back to after logging in, or "/" if `next` is missing or points off-site. */
export function safeNext(next: string | null): string {
  if (!next || !next.startsWith("/") || next.startsWith("//") || next.startsWith(API_PREFIX)) return "/";
  return next;
}
