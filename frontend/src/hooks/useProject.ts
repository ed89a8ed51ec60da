import { projectsApi } from "../api/projects";
import type { components } from "../api/schema";
import { useLocation } from "../router";
import { useLoad } from "./useLoad";

export type Project = components["schemas"]["ProjectPublic"];

/** The project the page shows: ?project=<id>, else the first the user can see. */
export function useProject(): {
  projects: Project[];
  project: Project | null;
  error: string | null;
  loading: boolean;
} {
  const { query } = useLocation();
  const { data, error, loading } = useLoad(() => projectsApi.list(), []);
  const projects = data?.items ?? [];
  const wanted = Number(query.get("project"));
  const project = projects.find((p) => p.id === wanted) ?? projects[0] ?? null;
  return { projects, project, error, loading };
}
