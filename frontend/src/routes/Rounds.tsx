import { roundsApi } from "../api/rounds";
import { ProjectPicker, Status } from "../components/Dashboard/project";
import { RoundsChart } from "../components/Rounds/RoundsChart";
import { RoundsTable } from "../components/Rounds/RoundsTable";
import { StartRound } from "../components/Rounds/StartRound";
import { useSession } from "../hooks/session";
import { useLoad } from "../hooks/useLoad";
import { useProject } from "../hooks/useProject";
import "../components/Dashboard/dashboard.css";

/** On-policy rounds: the model's own drives as labeling work, round by round. */
export function Rounds() {
  const { projects, project, error: pErr, loading: pLoading } = useProject();
  const { state } = useSession();
  const isAdmin = state.status === "authenticated" && state.user.role === "admin";
  const { data, error, loading, reload } = useLoad(
    async () => (project ? roundsApi.list(project.id) : { data: undefined, error: undefined }),
    [project?.id],
    5_000,
  );
  const rounds = data?.items ?? [];
  const cancel = async (id: number) => {
    await roundsApi.cancel(id);
    await reload();
  };
  return (
    <section class="page" aria-labelledby="page-title">
      <header class="page-header">
        <h1 id="page-title">Rounds</h1>
        <ProjectPicker projects={projects} project={project} />
        <p class="lede">
          Round 0 is the demonstrations; each later round trains on the rounds before it, then the model
          drives and its own drives are labeled — where it goes wrong is where feedback teaches most.
        </p>
      </header>
      <Status loading={(pLoading || loading) && !data} error={pErr ?? error} />
      {project && data && (
        <>
          <div class="section">
            <RoundsChart rounds={rounds} />
          </div>
          <section class="section" aria-labelledby="rounds-title">
            <h2 id="rounds-title">Rounds of {project.name}</h2>
            <RoundsTable rounds={rounds} onCancel={isAdmin ? (r) => void cancel(r.id) : undefined} />
          </section>
          {isAdmin && (
            <div class="section">
              <StartRound projectId={project.id} rounds={rounds} onStarted={() => void reload()} />
            </div>
          )}
        </>
      )}
    </section>
  );
}
