import { useState } from "preact/hooks";
import { jobsApi } from "../../api/jobs";
import { projectsApi } from "../../api/projects";
import { roundsApi } from "../../api/rounds";
import type { components } from "../../api/schema";
import { errorMessage } from "../../api/errors";
import { useLoad } from "../../hooks/useLoad";
import { useSession } from "../../hooks/session";
import { roundPeople } from "./drivers";
import type { Round } from "./roundsChart";

type Labeler = "synthetic" | "annotators" | "live";

type Intervener = NonNullable<components["schemas"]["RoundCreate"]["intervener"]>;
/** The synthetic intervener's presets (backseat/sim/intervener.py INTERVENER_PRESETS, an enum in the
 * OpenAPI): a record over the enum, so a preset added or dropped there fails the type check here. */
const INTERVENERS: Record<Intervener, true> = {
  "human-like": true,
  prompt: true,
  "human-like-nudging": true,
};

/** "Start next round": train on the chosen earlier rounds, evaluate, drive the model on training
 * tracks and queue those drives for labeling (backend/services/round_chain.py) — or, live, queue
 * drive-along tasks to the chosen annotators (or the synthetic intervener) and wait for them
 * (backend/services/drive_along_tasks.py). */
export function StartRound({
  projectId,
  rounds,
  onStarted,
}: {
  projectId: number;
  rounds: Round[];
  onStarted: () => void;
}) {
  const next = Math.max(0, ...rounds.map((r) => r.number)) + 1;
  const earlier = Array.from({ length: next }, (_, i) => i);
  const [include, setInclude] = useState<number[] | null>(null);
  const chosen = include ?? earlier;
  const [preset, setPreset] = useState("");
  const [labeler, setLabeler] = useState<Labeler>("synthetic");
  const [people, setPeople] = useState<number[]>([]);
  // live: people drive along, or (intervener set) the synthetic intervener does, in the worker
  const [intervener, setIntervener] = useState<Intervener | null>(null);
  const [alongMinutes, setAlongMinutes] = useState(2);
  const [trials, setTrials] = useState(4);
  const [minutes, setMinutes] = useState(2);
  const [compareBc, setCompareBc] = useState(true);
  // People's rounds leave the synthetic driver's labels out of the training data unless ticked.
  const [withSynthetic, setWithSynthetic] = useState(false);
  const [failure, setFailure] = useState<string | null>(null);
  const [busy, setBusy] = useState(false);
  const { data: options } = useLoad(() => jobsApi.trainingOptions(), []);
  const { data: members } = useLoad(() => projectsApi.members(projectId), [projectId]);
  const { state: session } = useSession();
  const choices = roundPeople(members?.items ?? [], session.status === "authenticated" ? session.user : null);
  const presetName = preset || options?.presets.find((p) => p.default)?.name || "backseat";
  const running = rounds.find((r) => r.status === "running");

  const submit = async (e: Event) => {
    e.preventDefault();
    setFailure(null);
    setBusy(true);
    const r = await roundsApi.start(projectId, {
      preset: presetName,
      rounds: chosen,
      labeler,
      annotator_ids: labeler === "annotators" || (labeler === "live" && !intervener) ? people : [],
      intervener: labeler === "live" ? intervener : null,
      drive_along_minutes: alongMinutes,
      labels: { review: "all", annotator_ids: null, include_synthetic: withSynthetic },
      trials,
      max_minutes: minutes,
      compare_bc: compareBc,
      fps: 2,
    });
    setBusy(false);
    if (r.data) {
      setInclude(null);
      onStarted();
    } else setFailure(errorMessage(r.error, `HTTP ${r.response.status}`));
  };
  const toggle = (list: number[], v: number) =>
    list.includes(v) ? list.filter((x) => x !== v) : [...list, v];

  return (
    <form class="card" aria-label="Start next round" onSubmit={(e) => void submit(e)}>
      <h2>Start round {next}</h2>
      <p class="muted">
        Trains a model on the chosen rounds' labeled drives (and behavioral cloning on the same data, to
        compare), evaluates it, drives it on training tracks and sends those drives to labeling as round{" "}
        {next}.
      </p>
      <fieldset class="field">
        <legend>Train on rounds</legend>
        {earlier.map((k) => (
          <label key={k} class="field--inline">
            <input
              type="checkbox"
              checked={chosen.includes(k)}
              onChange={() => setInclude(toggle(chosen, k).sort((a, b) => a - b))}
            />{" "}
            {k === 0 ? "0 (demonstrations and imports)" : String(k)}
          </label>
        ))}
      </fieldset>
      <label class="field field--inline">
        Preset
        <select value={presetName} onChange={(e) => setPreset((e.target as HTMLSelectElement).value)}>
          {(options?.presets ?? []).map((p) => (
            <option key={p.name} value={p.name}>
              {p.title}
            </option>
          ))}
        </select>
      </label>
      {/* a live round's drives are its drive-alongs: no rollouts of its own */}
      {labeler !== "live" && (
        <>
          <label class="field field--inline">
            Rollouts
            <input
              type="number"
              min={1}
              max={32}
              value={trials}
              onInput={(e) => setTrials(Number((e.target as HTMLInputElement).value))}
            />
          </label>
          <label class="field field--inline">
            At most (minutes in all)
            <input
              type="number"
              min={0.1}
              step={0.1}
              value={minutes}
              onInput={(e) => setMinutes(Number((e.target as HTMLInputElement).value))}
            />
          </label>
        </>
      )}
      <fieldset class="field">
        <legend>Who labels the round</legend>
        <label class="field--inline">
          <input type="radio" checked={labeler === "synthetic"} onChange={() => setLabeler("synthetic")} />{" "}
          The synthetic backseat driver
        </label>
        <label class="field--inline">
          <input type="radio" checked={labeler === "annotators"} onChange={() => setLabeler("annotators")} />{" "}
          Annotators
        </label>
        <label class="field--inline">
          <input type="radio" checked={labeler === "live"} onChange={() => setLabeler("live")} /> Live: drive
          along with the model and take over
        </label>
        {labeler === "live" && (
          <label class="field--inline">
            Driven along by{" "}
            <select
              aria-label="Driven along by"
              value={intervener ?? ""}
              onChange={(e) => setIntervener(((e.target as HTMLSelectElement).value as Intervener) || null)}
            >
              <option value="">the chosen annotators</option>
              {(Object.keys(INTERVENERS) as Intervener[]).map((name) => (
                <option key={name} value={name}>
                  the synthetic intervener ({name})
                </option>
              ))}
            </select>
          </label>
        )}
        {labeler === "live" && (
          <label class="field--inline">
            Minutes each
            <input
              type="number"
              min={0.05}
              max={30}
              step={0.05}
              value={alongMinutes}
              onInput={(e) => setAlongMinutes(Number((e.target as HTMLInputElement).value))}
            />
          </label>
        )}
        {(labeler === "annotators" || (labeler === "live" && !intervener)) &&
          choices.map((m) => (
            <label key={m.user_id} class="field--inline">
              <input
                type="checkbox"
                checked={people.includes(m.user_id)}
                onChange={() => setPeople(toggle(people, m.user_id))}
              />{" "}
              {m.username}
            </label>
          ))}
        {/* the seeded Demo's round 0 is labeled by the synthetic driver alone */}
        {(labeler === "annotators" || (labeler === "live" && !intervener)) && (
          <label class="field--inline">
            <input
              type="checkbox"
              checked={withSynthetic}
              onChange={() => setWithSynthetic(!withSynthetic)}
            />{" "}
            Also train on the synthetic driver's labels
          </label>
        )}
      </fieldset>
      <label class="field--inline">
        <input type="checkbox" checked={compareBc} onChange={() => setCompareBc(!compareBc)} /> Also train
        behavioral cloning on the same data
      </label>
      <div>
        <button type="submit" class="button" disabled={busy || !!running || !chosen.length}>
          Start next round
        </button>{" "}
        {running && <span class="muted">Round {running.number} is still running.</span>}
      </div>
      {failure && (
        <p role="alert" class="error">
          {failure}
        </p>
      )}
    </form>
  );
}
