// The app's pages. Issues 7 (labeling) and 8 (dashboard) replace the
// placeholders here; the shell builds its navigation from this list.
import type { ComponentType } from "preact";
import type { UserPublic } from "../api/client";
import { Home } from "./Home";
import { placeholder } from "./Placeholder";

export interface Page {
  path: string;
  title: string;
  component: ComponentType;
  /** Roles that see the page in the navigation; all roles when absent. */
  roles?: UserPublic["role"][];
}

export const HOME: Page = { path: "/", title: "Overview", component: Home };

export const PAGES: Page[] = [
  { path: "/label", title: "Label", component: placeholder("Label", "Replay assigned drives and record corrections with a gamepad.") },
  { path: "/dashboard", title: "Dashboard", component: placeholder("Dashboard", "Labeling progress and agreement between annotators.") },
  { path: "/datasets", title: "Datasets", component: placeholder("Datasets", "Snapshots of drives and feedback parameters.") },
  { path: "/jobs", title: "Jobs", component: placeholder("Jobs", "Training and evaluation jobs with live progress.") },
  { path: "/models", title: "Models", component: placeholder("Models", "Trained models and the evaluation leaderboard.") },
  { path: "/admin", title: "Admin", component: placeholder("Admin", "Users, roles, projects and API tokens."), roles: ["admin"] },
];

export function visiblePages(role: UserPublic["role"]): Page[] {
  return PAGES.filter((page) => !page.roles || page.roles.includes(role));
}
