import { useState } from "preact/hooks";
import { datasetsApi } from "../../api/datasets";
import { drivesApi } from "../../api/drives";
import { projectsApi } from "../../api/projects";
import { errorMessage } from "../../api/errors";
import type { components } from "../../api/schema";
import { Status } from "../Dashboard/project";
import { useLoad } from "../../hooks/useLoad";
import { FeedbackSummary } from "./FeedbackSummary";

type Dataset = components["schemas"]["DatasetPublic"];
type Review = "all" | "approved" | "not_rejected";

/** How a snapshot chose its labels (params.labels), in words. */
export function labelsText(params: Record<string, unknown>): string {
  const l = (params.labels ?? {}) as {
    review?: string;
    annotator_ids?: number[] | null;
    include_synthetic?: boolean;
  };
  const passes =
    l.review === "approved"
      ? "approved passes"
      : l.review === "not_rejected"
        ? "all but rejected passes"
        : "every pass";
  const who = l.annotator_ids
    ? `${passes}, ${l.annotator_ids.length} annotator${l.annotator_ids.length === 1 ? "" : "s"}`
    : passes;
  // Snapshots made before the option took every pass, the synthetic driver's included.
  return l.include_synthetic !== false && !l.annotator_ids ? `${who}, synthetic driver included` : who;
}

/** Pick drives and a feedback setting, see the feedback they give, then freeze the snapshot. */
export function SnapshotForm({
  projectId,
  onCreated,
}: {
  projectId: number;
  onCreated: (d: Dataset) => void;
}) {
  const drives = useLoad(() => drivesApi.list(projectId), [projectId]);
  const settings = useLoad(() => projectsApi.feedbackSettings(projectId), [projectId]);
  const [name, setName] = useState("");
  const [picked, setPicked] = useState<number[] | null>(null);
  const [setting, setSetting] = useState("default@");
  const [fps, setFps] = useState("2");
  const [valFrac, setValFrac] = useState("0.15");
  const [review, setReview] = useState<Review>("all");
  const [annotators, setAnnotators] = useState<number[] | null>(null);
  const members = useLoad(() => projectsApi.members(projectId), [projectId]);
  const people = (members.data?.items ?? []).filter((m) => m.role !== "viewer");
  // The synthetic backseat driver is an annotator of its own, left out unless ticked.
  const team = useLoad(() => projectsApi.team(projectId), [projectId]);
  const synthetic = (team.data?.annotators ?? []).filter((a) => a.synthetic);
  // Ticked from the start only where nobody else has labeled anything (the Demo), and says so.
  const onlySynthetic =
    synthetic.length > 0 && !(team.data?.annotators ?? []).some((a) => !a.synthetic && a.labeled_frames > 0);
  const [picks, setSynth] = useState<number[] | null>(null);
  const synth = picks ?? (onlySynthetic ? synthetic.map((a) => a.user_id) : []);
  const allSynth = synthetic.length > 0 && synthetic.every((a) => synth.includes(a.user_id));
  const labelIds =
    allSynth || !synth.length ? annotators : [...(annotators ?? people.map((m) => m.user_id)), ...synth];
  const includeSynthetic = allSynth && !annotators;
  const [busy, setBusy] = useState(false);
  const [failure, setFailure] = useState<string | null>(null);

  const all = drives.data?.items ?? [];
  const chosen = picked ?? all.map((d) => d.id);
  const [settingName, settingVersion] = setting.split("@") as [string, string];
  const version = settingVersion ? Number(settingVersion) : undefined;
  const preview = useLoad(
    async () =>
      chosen.length
        ? projectsApi.feedbackHistogram(projectId, {
            drive_ids: chosen,
            setting: settingName,
            version,
            bins: 40,
            review,
            include_synthetic: includeSynthetic,
            ...(labelIds ? { annotator_ids: labelIds } : {}),
          })
        : { data: undefined, error: { error: { message: "Choose at least one drive." } } },
    [projectId, chosen.join(","), setting, review, labelIds?.join(",") ?? "all", includeSynthetic],
  );
  const chosenPeople = annotators ?? people.map((m) => m.user_id);
  const togglePerson = (id: number) =>
    setAnnotators(chosenPeople.includes(id) ? chosenPeople.filter((x) => x !== id) : [...chosenPeople, id]);

  const toggle = (id: number) =>
    setPicked(chosen.includes(id) ? chosen.filter((x) => x !== id) : [...chosen, id]);
  // Rounds (0: demonstrations and imports; k: rollouts of round k's model): take or leave all
  // of a round's drives at once.
  const rounds = [...new Set(all.map((d) => d.round))].sort((a, b) => a - b);
  const ofRound = (k: number) => all.filter((d) => d.round === k).map((d) => d.id);
  const roundChosen = (k: number) => ofRound(k).every((id) => chosen.includes(id));
  const toggleRound = (k: number) => {
    const ids = ofRound(k);
    setPicked(roundChosen(k) ? chosen.filter((x) => !ids.includes(x)) : [...new Set([...chosen, ...ids])]);
  };

  const submit = async (e: Event) => {
    e.preventDefault();
    setBusy(true);
    setFailure(null);
    const { data, error } = await datasetsApi.create(projectId, {
      name,
      drive_ids: chosen,
      feedback_setting: settingName,
      feedback_version: version ?? null,
      fps: fps === "" ? null : Number(fps),
      split: { val_frac: Number(valFrac), how: "blocks", seed: 0 },
      labels: { review, annotator_ids: labelIds, include_synthetic: includeSynthetic },
    });
    setBusy(false);
    if (data) {
      setName("");
      onCreated(data);
    } else setFailure(errorMessage(error, "The snapshot could not be created."));
  };

  return (
    <div class="grid-2">
      <form class="card" onSubmit={submit} aria-label="New snapshot">
        <h2>New snapshot</h2>
        <p class="muted" style={{ marginTop: "0.25rem" }}>
          Freezes the chosen drives' current labels and the feedback they give under a setting.
        </p>
        <div class="form-grid">
          <label class="field" style={{ gridColumn: "span 2" }}>
            Name
            <input
              value={name}
              required
              maxLength={100}
              onInput={(e) => setName((e.target as HTMLInputElement).value)}
            />
          </label>
          <label class="field">
            Feedback setting
            <select value={setting} onChange={(e) => setSetting((e.target as HTMLSelectElement).value)}>
              <option value="default@">default (latest)</option>
              {(settings.data?.items ?? [])
                .filter((s) => s.version > 0)
                .map((s) => (
                  <option key={`${s.name}@${s.version}`} value={`${s.name}@${s.version}`}>
                    {s.name} v{s.version} (ε {String(s.params.eps_deg)}°, {String(s.params.normalize)})
                  </option>
                ))}
            </select>
          </label>
          <label class="field">
            Sampling (frames/s)
            <input
              type="number"
              min="0"
              step="any"
              value={fps}
              onInput={(e) => setFps((e.target as HTMLInputElement).value)}
            />
          </label>
          <label class="field">
            Validation share
            <input
              type="number"
              min="0"
              max="0.9"
              step="0.01"
              value={valFrac}
              onInput={(e) => setValFrac((e.target as HTMLInputElement).value)}
            />
          </label>
        </div>
        <fieldset class="fieldset">
          <legend>
            Drives ({chosen.length} of {all.length})
          </legend>
          <Status loading={drives.loading} error={drives.error} />
          {rounds.length > 1 && (
            <div role="group" aria-label="Rounds">
              {rounds.map((k) => (
                <label key={k} class="field field--check">
                  <input type="checkbox" checked={roundChosen(k)} onChange={() => toggleRound(k)} />
                  {k === 0 ? "Round 0 (demonstrations and imports)" : `Round ${k} (rollouts)`}
                </label>
              ))}
            </div>
          )}
          <div class="drive-list">
            {all.map((d) => (
              <label key={d.id} class="field field--check">
                <input type="checkbox" checked={chosen.includes(d.id)} onChange={() => toggle(d.id)} />
                {d.name}{" "}
                <span class="muted">
                  ({(d.duration_s / 60).toFixed(1)} min{d.round ? `, round ${d.round}` : ""})
                </span>
              </label>
            ))}
            {!drives.loading && !all.length && <span class="muted">No drives in this project yet.</span>}
          </div>
        </fieldset>
        <fieldset class="fieldset">
          <legend>Labels</legend>
          <label class="field">
            Passes
            <select
              aria-label="Passes"
              value={review}
              onChange={(e) => setReview((e.target as HTMLSelectElement).value as Review)}
            >
              <option value="all">Every pass</option>
              <option value="approved">Approved passes only</option>
              <option value="not_rejected">Every pass but rejected ones</option>
            </select>
          </label>
          <div class="drive-list" role="group" aria-label="Annotators">
            {people.map((m) => (
              <label key={m.user_id} class="field field--check">
                <input
                  type="checkbox"
                  checked={chosenPeople.includes(m.user_id)}
                  onChange={() => togglePerson(m.user_id)}
                />
                {m.username}
              </label>
            ))}
            {synthetic.map((a) => (
              <label key={a.user_id} class="field field--check">
                <input
                  type="checkbox"
                  checked={synth.includes(a.user_id)}
                  onChange={() =>
                    setSynth(
                      synth.includes(a.user_id)
                        ? synth.filter((x) => x !== a.user_id)
                        : [...synth, a.user_id],
                    )
                  }
                />
                {a.username} <span class="badge">synthetic driver</span>
              </label>
            ))}
          </div>
          {synthetic.length > 0 && !synth.length && (
            <p class="muted">The synthetic driver's labels are left out unless ticked.</p>
          )}
          {picks === null && onlySynthetic && (
            <p class="muted">The synthetic driver is ticked: only it has labeled this project's drives.</p>
          )}
        </fieldset>
        <div class="form-actions">
          <button type="submit" class="button" disabled={busy || !name || !chosen.length}>
            {busy ? "Creating…" : "Create snapshot"}
          </button>
          {failure && (
            <p role="alert" class="error">
              {failure}
            </p>
          )}
        </div>
      </form>
      <div aria-live="polite">
        {preview.data ? (
          <FeedbackSummary hist={preview.data} title="Preview: feedback of the chosen drives" />
        ) : (
          <Status loading={preview.loading} error={preview.error} />
        )}
      </div>
    </div>
  );
}
