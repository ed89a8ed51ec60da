import { api } from "../../api/client";
import type { components } from "../../api/schema";
import { navigate, useLocation } from "../../router";
import { useLoad } from "./useLoad";

export type Project = components["schemas"]["ProjectPublic"];

/** The project the page shows: ?project=<id>, else the first the user can see. */
export function useProject(): { projects: Project[]; project: Project | null; error: string | null; loading: boolean } {
  const { query } = useLocation();
  const { data, error, loading } = useLoad(() => api.GET("/api/projects"), []);
  const projects = data?.items ?? [];
  const wanted = Number(query.get("project"));
  const project = projects.find((p) => p.id === wanted) ?? projects[0] ?? null;
  return { projects, project, error, loading };
}

export function ProjectPicker({ projects, project }: { projects: Project[]; project: Project | null }) {
  const { path, query } = useLocation();
  if (projects.length <= 1) return project ? <span class="muted">Project {project.name}</span> : null;
  return (
    <label class="field field--inline">
      Project
      <select
        value={project?.id ?? ""}
        onChange={(e) => {
          const q = new URLSearchParams(query);
          q.set("project", (e.target as HTMLSelectElement).value);
          navigate(`${path}?${q.toString()}`);
        }}
      >
        {projects.map((p) => (
          <option key={p.id} value={p.id}>
            {p.name}
          </option>
        ))}
      </select>
    </label>
  );
}

export function Status({ loading, error }: { loading: boolean; error: string | null }) {
  if (error) return <p role="alert" class="error">{error}</p>;
  if (loading) return <p class="muted" role="status">Loading…</p>;
  return null;
}
