import { useEffect } from "preact/hooks";
import { AppShell } from "./components/AppShell/AppShell";
import { useSession } from "./hooks/session";
import { isUnder, navigate, safeNext, useLocation } from "./router";
import { HOME, PAGES } from "./routes";
import { Login } from "./routes/Login";
import { NotFound } from "./routes/NotFound";

export function App() {
  const { state, logout } = useSession();
  const { path, query } = useLocation();

  // Redirects happen after render, never during it.
  useEffect(() => {
    if (state.status === "anonymous" && path !== "/login") {
      navigate(`/login?next=${encodeURIComponent(path + window.location.search)}`, { replace: true });
    } else if (state.status === "authenticated" && path === "/login") {
      navigate(safeNext(query.get("next")), { replace: true });
    }
  }, [state.status, path, query]);

  if (state.status === "loading") {
    return (
      <p class="loading" role="status">
        Loading…
      </p>
    );
  }
  if (state.status === "anonymous") {
    document.title = "Log in · Backseat";
    return path === "/login" ? <Login /> : null;
  }
  if (path === "/login") return null;

  const page = path === HOME.path ? HOME : PAGES.find((candidate) => isUnder(path, candidate.path));
  const Page = page?.component;
  document.title = `${page ? page.title : "Not found"} · Backseat`;
  return (
    <AppShell user={state.user} path={path} onLogout={() => void logout()}>
      {Page ? <Page /> : <NotFound path={path} />}
    </AppShell>
  );
}
