import { ProjectPicker, Status } from "../components/Dashboard/project";
import { useProject } from "../hooks/useProject";
import "../components/Dashboard/dashboard.css";
import "../components/Labeling/labeling.css";
import { ReviewQueue } from "../components/Review/ReviewQueue";

/** /review: project admins approve completed passes or send them back with a comment. */
export function Review() {
  const { projects, project, error, loading } = useProject();
  return (
    <section class="page" aria-labelledby="page-title">
      <header class="page-header">
        <h1 id="page-title">Review</h1>
        <ProjectPicker projects={projects} project={project} />
        <p class="lede">
          Open a completed pass on the replay view (its corrections and feedback on the timeline), then
          approve it, or send it back with what to fix. Datasets can then take approved passes only.
        </p>
      </header>
      <Status loading={loading} error={error} />
      {project && <ReviewQueue projectId={project.id} />}
    </section>
  );
}
