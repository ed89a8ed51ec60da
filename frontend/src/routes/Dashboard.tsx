import { useMemo } from "preact/hooks";
import { projectsApi } from "../api/projects";
import { roundsApi } from "../api/rounds";
import { ChartCard, HBarList, LineChart } from "../components/Charts/charts";
import { AgreementPanel } from "../components/Dashboard/Agreement";
import { ProjectPicker, Status } from "../components/Dashboard/project";
import { useProject } from "../hooks/useProject";
import { useLoad } from "../hooks/useLoad";
import "../components/Dashboard/dashboard.css";
import { minutesPerDay, num, PALETTE, pct } from "../lib/charts";
import { navigate, useLocation } from "../router";
import { SyntheticBadge } from "../components/Drives/synthetic";
import { RoundsChart } from "../components/Rounds/RoundsChart";
import { Link } from "../components/Link/Link";

/** The team page: labeling progress per annotator and per drive, and annotator agreement. */
export function Dashboard() {
  const { projects, project, error: pErr, loading: pLoading } = useProject();
  const { query } = useLocation();
  const {
    data: team,
    error,
    loading,
  } = useLoad(
    async () => (project ? projectsApi.team(project.id) : { data: undefined, error: undefined }),
    [project?.id],
    15_000,
  );
  const { data: rounds } = useLoad(
    async () => (project ? roundsApi.list(project.id) : { data: undefined, error: undefined }),
    [project?.id],
    15_000,
  );
  const shared = (team?.drives ?? []).filter((d) => d.n_annotators >= 2);
  const selected = Number(query.get("drive")) || shared[0]?.drive_id || null;

  const perDay = useMemo(() => minutesPerDay(team?.sessions ?? []), [team]);
  // One colour per annotator on every chart of the page (by name, so the orders may differ).
  const colorOf = useMemo(() => {
    const names = [...new Set([...(team?.annotators ?? []).map((a) => a.username), ...perDay.users])].sort();
    return (u: string) => PALETTE[names.indexOf(u) % PALETTE.length] as string;
  }, [team, perDay]);
  // Stacked bars: each series carries the running sum and later (shorter) ones draw on top.
  const dayLines = useMemo(() => {
    const running = perDay.days.map(() => 0);
    const stacked = perDay.users.map((u, i) => ({
      label: u,
      color: colorOf(u),
      values: (perDay.minutes[i] ?? []).map((v, d) => (running[d] = (running[d] ?? 0) + v)),
    }));
    return stacked.reverse();
  }, [perDay, colorOf]);
  const dayX = useMemo(() => perDay.days.map((_, i) => i), [perDay]);
  // People's work in the totals; the synthetic backseat driver's apart.
  const humans = (team?.annotators ?? []).filter((a) => !a.synthetic);
  const totalMinutes = humans.reduce((s, a) => s + a.labeled_minutes, 0);
  const syntheticMinutes = (team?.annotators ?? [])
    .filter((a) => a.synthetic)
    .reduce((s, a) => s + a.labeled_minutes, 0);
  const covered = (team?.drives ?? []).filter((d) => d.coverage >= 0.999).length;

  const pick = (driveId: number) => {
    const q = new URLSearchParams(query);
    q.set("drive", String(driveId));
    navigate(`/dashboard?${q.toString()}`);
  };

  return (
    <section class="page" aria-labelledby="page-title">
      <header class="page-header">
        <h1 id="page-title">Team</h1>
        <ProjectPicker projects={projects} project={project} />
        <p class="lede">
          Labeling progress per annotator and drive, and how well annotators agree on the drives they share.
        </p>
      </header>
      <Status loading={(pLoading || loading) && !team} error={pErr ?? error} />
      {!pLoading && !project && <p class="empty">No project yet. An admin creates one under Admin.</p>}
      {team && (
        <>
          <div class="tiles" role="group" aria-label="Totals">
            <Tile value={String(humans.length)} label="annotators" />
            <Tile value={num(totalMinutes, 1)} label="minutes labeled" />
            <Tile value={`${covered} / ${team.drives.length}`} label="drives fully covered by people" />
            {syntheticMinutes > 0 && (
              <Tile value={num(syntheticMinutes, 1)} label="minutes by the synthetic driver" />
            )}
            <Tile value={String(shared.length)} label="drives with 2+ annotators" />
          </div>

          <div class="grid-2 section">
            <ChartCard title="Labeled minutes per annotator">
              <HBarList
                items={team.annotators.map((a) => ({
                  label: a.username,
                  value: a.labeled_minutes,
                  color: colorOf(a.username),
                }))}
                unit="min"
                label="Labeled minutes per annotator"
              />
            </ChartCard>
            <ChartCard
              title="Sessions over time"
              caption="Minutes of drive played while labeling per day, relabels and imports included (so more than the current labels' minutes)"
            >
              <LineChart
                x={dayX}
                lines={dayLines}
                xLabel="day"
                yLabel="minutes"
                bars
                categories={perDay.days}
                height={200}
                label="Labeled minutes per annotator per day"
              />
            </ChartCard>
          </div>

          <section class="section" aria-labelledby="annotators-title">
            <h2 id="annotators-title">Annotators</h2>
            <div class="table-wrap">
              <table class="table" aria-label="Annotators">
                <thead>
                  <tr>
                    <th scope="col">Annotator</th>
                    <th scope="col" class="num">
                      Labeled minutes
                    </th>
                    <th scope="col" class="num">
                      Frames
                    </th>
                    <th scope="col" class="num">
                      Drives done / assigned
                    </th>
                    <th scope="col" class="num">
                      Drives labeled
                    </th>
                    <th scope="col" class="num" title="Labeling passes with stored corrections">
                      Passes
                    </th>
                    <th
                      scope="col"
                      class="num"
                      title="Sittings: batches less than 30 min apart, over any passes and drives"
                    >
                      Sessions
                    </th>
                    <th
                      scope="col"
                      class="num"
                      title="Times they took the wheel from the model, over their drive-alongs"
                    >
                      Takeovers
                    </th>
                    <th
                      scope="col"
                      class="num"
                      title="Minutes driving along with a model: the whole drive-alongs, not only the takeovers"
                    >
                      Engaged minutes
                    </th>
                    <th scope="col">Last active</th>
                  </tr>
                </thead>
                <tbody>
                  {team.annotators.map((a) => (
                    <tr key={a.user_id}>
                      <th scope="row">
                        {a.username} {a.synthetic && <SyntheticBadge />}
                      </th>
                      <td class="num">{num(a.labeled_minutes, 1)}</td>
                      <td class="num">{a.labeled_frames.toLocaleString()}</td>
                      <td class="num">
                        {a.drives_done} / {a.drives_assigned}
                      </td>
                      <td class="num">{a.drives_labeled}</td>
                      <td class="num">{a.passes ?? 0}</td>
                      <td class="num">{a.sessions}</td>
                      <td class="num">{a.drive_alongs ? a.takeovers : "–"}</td>
                      <td class="num">{a.drive_alongs ? num(a.engaged_minutes ?? 0, 1) : "–"}</td>
                      <td>{a.last_active ? new Date(a.last_active).toLocaleString() : "–"}</td>
                    </tr>
                  ))}
                  {!team.annotators.length && (
                    <tr>
                      <td colSpan={10} class="empty">
                        Nobody has labeled yet.
                      </td>
                    </tr>
                  )}
                </tbody>
              </table>
            </div>
          </section>

          <section class="section" aria-labelledby="drives-title">
            <h2 id="drives-title">Drives</h2>
            <div class="table-wrap">
              <table class="table" aria-label="Drives">
                <thead>
                  <tr>
                    <th scope="col">Drive</th>
                    <th scope="col" class="num">
                      Length
                    </th>
                    <th scope="col" title="Frames people labeled; the synthetic driver's are counted apart">
                      Coverage
                    </th>
                    <th scope="col" class="num">
                      Annotators
                    </th>
                    <th scope="col">Who</th>
                    <th scope="col" class="actions" />
                  </tr>
                </thead>
                <tbody>
                  {team.drives.map((d) => (
                    <tr key={d.drive_id} aria-selected={d.drive_id === selected}>
                      <th scope="row">{d.name}</th>
                      <td class="num">{num(d.duration_s / 60, 1)} min</td>
                      <td>
                        <span class={`meter${d.coverage >= 0.999 ? " meter--ok" : ""}`}>
                          <span style={{ width: `${Math.round(d.coverage * 100)}%` }} />
                        </span>
                        {pct(d.coverage)}
                        {d.synthetic_covered_frames > 0 && (
                          <span class="muted"> (synthetic driver: {pct(d.synthetic_coverage)})</span>
                        )}
                      </td>
                      <td class="num">{d.n_annotators}</td>
                      <td class="muted">
                        {d.annotators
                          .map((a) => `${a.username}${a.synthetic ? " (synthetic)" : ""} ${pct(a.fraction)}`)
                          .join(", ") || "–"}
                      </td>
                      <td class="actions">
                        {d.n_annotators >= 2 && (
                          <button
                            type="button"
                            class="button button--quiet button--small"
                            onClick={() => pick(d.drive_id)}
                            aria-label={`Agreement on ${d.name}`}
                          >
                            Agreement
                          </button>
                        )}
                      </td>
                    </tr>
                  ))}
                </tbody>
              </table>
            </div>
          </section>
          {selected ? <AgreementPanel driveId={selected} /> : null}
          {rounds && rounds.items.length > 0 && (
            <section class="section" aria-labelledby="rounds-title">
              <h2 id="rounds-title">Rounds</h2>
              <RoundsChart rounds={rounds.items} />
              <p class="muted">
                <Link href={`/rounds?project=${project?.id ?? ""}`}>All rounds</Link>
              </p>
            </section>
          )}
        </>
      )}
    </section>
  );
}

function Tile({ value, label }: { value: string; label: string }) {
  return (
    <div class="tile">
      <div class="tile__value">{value}</div>
      <div class="tile__label">{label}</div>
    </div>
  );
}
