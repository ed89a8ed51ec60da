import { useState } from "preact/hooks";
import { projectsApi } from "../api/projects";
import { usersApi } from "../api/users";
import { errorMessage } from "../api/errors";
import { Members } from "../components/Admin/Members";
import { Tokens } from "../components/Admin/Tokens";
import { Users } from "../components/Admin/Users";
import { ProjectPicker } from "../components/Dashboard/project";
import { useProject } from "../hooks/useProject";
import { useLoad } from "../hooks/useLoad";
import "../components/Dashboard/dashboard.css";

/** Users and roles, project members and drive assignments, API tokens. */
export function Admin() {
  const { projects, project } = useProject();
  const users = useLoad(() => usersApi.list(), []);
  const [name, setName] = useState("");
  const [failure, setFailure] = useState<string | null>(null);

  const createProject = async (e: Event) => {
    e.preventDefault();
    const { error } = await projectsApi.create({ name, description: "" });
    if (error) return setFailure(errorMessage(error));
    setFailure(null);
    setName("");
    window.location.reload();
  };

  return (
    <section class="page" aria-labelledby="page-title">
      <header class="page-header">
        <h1 id="page-title">Admin</h1>
        <ProjectPicker projects={projects} project={project} />
        <form
          onSubmit={createProject}
          class="field--inline field"
          aria-label="New project"
          style={{ marginLeft: "auto" }}
        >
          <input
            value={name}
            placeholder="new project name"
            required
            aria-label="New project name"
            onInput={(e) => setName((e.target as HTMLInputElement).value)}
          />
          <button type="submit" class="button button--small">
            Create project
          </button>
          {failure && (
            <span role="alert" class="error">
              {failure}
            </span>
          )}
        </form>
      </header>
      <div class="grid-2">
        <Users users={users} />
        {project ? (
          <Members projectId={project.id} users={users.data?.items ?? []} />
        ) : (
          <p class="empty">Create a project first.</p>
        )}
      </div>
      <div class="section">
        <Tokens />
      </div>
    </section>
  );
}
