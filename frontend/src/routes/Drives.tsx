import { ProjectPicker, Status } from "../components/Dashboard/project";
import { useProject } from "../hooks/useProject";
import { BulkAssign } from "../components/Assign/BulkAssign";
import { useLoad } from "../hooks/useLoad";
import "../components/Dashboard/dashboard.css";
import { listDrives } from "../components/Drives/api";
import { DriveList } from "../components/Drives/DriveList";
import { UploadForm } from "../components/Drives/UploadForm";
import { CameraForm } from "../components/Drives/CameraForm";
import "../components/Drives/drives.css";
import { useSession } from "../hooks/session";

/** /drives: upload a drive to a project in any supported format; list, delete and restore drives. */
export function Drives() {
  const { projects, project, error, loading } = useProject();
  const { state } = useSession();
  const admin = state.status === "authenticated" && state.user.role === "admin";
  const list = useLoad(
    async () => (project ? listDrives(project.id, admin) : { data: undefined, error: undefined }),
    [project?.id, admin],
  );
  return (
    <section class="page" aria-labelledby="page-title">
      <header class="page-header">
        <h1 id="page-title">Drives</h1>
        <ProjectPicker projects={projects} project={project} />
        <p class="lede">Import recorded drives into a project, in any of the formats the form lists.</p>
      </header>
      <Status loading={loading} error={error} />
      {!loading && !project && <p class="empty">Create a project on the Admin page first.</p>}
      {/* Only admins may upload or assign (the API refuses the others): not offered to them either. */}
      {project && admin && <CameraForm key={`camera-${project.id}`} projectId={project.id} />}
      {project && admin && (
        <UploadForm key={project.id} projectId={project.id} onUploaded={() => void list.reload()} />
      )}
      {project && <DriveList list={list} canRestore={admin} />}
      {project && admin && (
        <BulkAssign key={project.id} projectId={project.id} drives={list.data?.items ?? []} />
      )}
    </section>
  );
}
