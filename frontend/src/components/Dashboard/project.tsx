import type { Project } from "../../hooks/useProject";
import { navigate, useLocation } from "../../router";

export type { Project };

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
  if (error)
    return (
      <p role="alert" class="error">
        {error}
      </p>
    );
  if (loading)
    return (
      <p class="muted" role="status">
        Loading…
      </p>
    );
  return null;
}
