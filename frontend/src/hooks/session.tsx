// Who is logged in. The session itself is the http-only cookie; this only
// mirrors /api/auth/me so the UI knows the user and role.
import type { ComponentChildren } from "preact";
import { createContext } from "preact";
import { useCallback, useContext, useEffect, useMemo, useState } from "preact/hooks";
import { onSessionLost, type UserPublic } from "../api/client";
import { authApi } from "../api/auth";
import { errorMessage } from "../api/errors";
import { CSRF_COOKIE, readCookie } from "../api/middleware";
import { navigate } from "../router";

export type SessionState =
  { status: "loading" } | { status: "anonymous" } | { status: "authenticated"; user: UserPublic };

export interface Session {
  state: SessionState;
  /** Resolves to null on success, or the message to show under the form. */
  login: (username: string, password: string) => Promise<string | null>;
  logout: () => Promise<void>;
}

const SessionContext = createContext<Session | null>(null);

function toLogin(): void {
  const here = window.location.pathname + window.location.search;
  if (window.location.pathname === "/login") return;
  navigate(`/login?next=${encodeURIComponent(here)}`, { replace: true });
}

export function SessionProvider({ children }: { children: ComponentChildren }) {
  const [state, setState] = useState<SessionState>({ status: "loading" });

  const refresh = useCallback(async () => {
    // The login sets the readable CSRF cookie beside the http-only session cookie, with the
    // same lifetime: without it there is no session to ask about (and no 401 in the console).
    if (!readCookie(document.cookie, CSRF_COOKIE)) {
      setState({ status: "anonymous" });
      return;
    }
    const { data } = await authApi.me();
    setState(data ? { status: "authenticated", user: data } : { status: "anonymous" });
  }, []);

  useEffect(() => {
    void refresh();
    return onSessionLost(() => {
      setState({ status: "anonymous" });
      toLogin();
    });
  }, [refresh]);

  const login = useCallback(async (username: string, password: string) => {
    const { data, error, response } = await authApi.login(username, password);
    if (data) {
      setState({ status: "authenticated", user: data });
      return null;
    }
    if (response.status === 401) return errorMessage(error, "Wrong username or password.");
    if (response.status === 429) return errorMessage(error, "Too many failed attempts. Try again later.");
    return errorMessage(error, `Login failed (HTTP ${response.status}).`);
  }, []);

  const logout = useCallback(async () => {
    await authApi.logout();
    setState({ status: "anonymous" });
    navigate("/login", { replace: true });
  }, []);

  const value = useMemo(() => ({ state, login, logout }), [state, login, logout]);
  return <SessionContext.Provider value={value}>{children}</SessionContext.Provider>;
}

export function useSession(): Session {
  const session = useContext(SessionContext);
  if (!session) throw new Error("useSession() outside <SessionProvider>");
  return session;
}
