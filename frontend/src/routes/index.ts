// The app's pages; the shell builds its navigation from this list.
import type { ComponentType } from "preact";
import type { UserPublic } from "../api/client";
import { Admin } from "./Admin";
import { Dashboard } from "./Dashboard";
import { Datasets } from "./Datasets";
import { Drive } from "./Drive";
import { Drives } from "./Drives";
import { Home } from "./Home";
import { Jobs } from "./Jobs";
import { Label } from "./Label";
import { Models } from "./Models";
import { Review } from "./Review";
import { Rounds } from "./Rounds";

export interface Page {
  path: string;
  title: string;
  component: ComponentType;
  /** Roles that see the page in the navigation; all roles when absent. */
  roles?: UserPublic["role"][];
}

export const HOME: Page = { path: "/", title: "Overview", component: Home };

export const PAGES: Page[] = [
  { path: "/label", title: "Label", component: Label },
  { path: "/dashboard", title: "Dashboard", component: Dashboard },
  { path: "/review", title: "Review", component: Review, roles: ["admin"] },
  { path: "/drives", title: "Drives", component: Drives, roles: ["admin"] },
  { path: "/drive", title: "Drive", component: Drive, roles: ["admin"] },
  { path: "/datasets", title: "Datasets", component: Datasets },
  { path: "/jobs", title: "Jobs", component: Jobs },
  { path: "/models", title: "Models", component: Models },
  { path: "/rounds", title: "Rounds", component: Rounds },
  { path: "/admin", title: "Admin", component: Admin, roles: ["admin"] },
];

export function visiblePages(role: UserPublic["role"]): Page[] {
  return PAGES.filter((page) => !page.roles || page.roles.includes(role));
}
