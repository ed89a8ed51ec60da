import type { ComponentChildren } from "preact";
import type { UserPublic } from "../../api/client";
import { HOME, visiblePages } from "../../routes";
import { isUnder } from "../../router";
import { Link } from "../Link/Link";

interface Props {
  user: UserPublic;
  path: string;
  onLogout: () => void;
  children: ComponentChildren;
}

/** Header with the navigation and the logged-in user; the page below. */
export function AppShell({ user, path, onLogout, children }: Props) {
  const pages = visiblePages(user.role);
  return (
    <div class="shell">
      <header class="shell__header">
        <Link href={HOME.path} class="shell__brand" aria-current={path === HOME.path ? "page" : undefined}>
          Backseat
        </Link>
        <nav aria-label="Main" class="shell__nav">
          <ul>
            {pages.map((page) => (
              <li key={page.path}>
                <Link href={page.path} aria-current={isUnder(path, page.path) ? "page" : undefined}>
                  {page.title}
                </Link>
              </li>
            ))}
          </ul>
        </nav>
        <div class="shell__user" aria-label="Account" role="group">
          <span>
            Signed in as <strong data-testid="current-user">{user.username}</strong>{" "}
            <span class="muted">({user.role})</span>
          </span>
          <button type="button" class="button button--quiet" onClick={onLogout}>
            Log out
          </button>
        </div>
      </header>
      <main class="shell__main">{children}</main>
    </div>
  );
}
