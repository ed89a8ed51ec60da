import { useState } from "preact/hooks";
import { modelsApi } from "../../api/models";
import { errorMessage } from "../../api/errors";

/** An evaluation's trials saved as drives of the project for labeling (worker/rollouts.py). */
export function SendToLabeling({ evaluationId, trials }: { evaluationId: number; trials: number }) {
  const [n, setN] = useState(Math.min(2, trials));
  const [minutes, setMinutes] = useState(5);
  const [round, setRound] = useState(1);
  const [note, setNote] = useState<string | null>(null);
  const [failure, setFailure] = useState<string | null>(null);
  const submit = async (e: Event) => {
    e.preventDefault();
    setNote(null);
    setFailure(null);
    const r = await modelsApi.rollouts(evaluationId, { trials: n, max_minutes: minutes, round });
    if (r.data)
      setNote(
        `Queued: ${r.data.trials} trial(s) will appear in the project's drives (round ${r.data.round}).`,
      );
    else setFailure(errorMessage(r.error, `HTTP ${r.response.status}`));
  };
  return (
    <form
      class="drive__setup"
      aria-label={`Send evaluation ${evaluationId} to labeling`}
      onSubmit={(e) => void submit(e)}
    >
      <label class="field field--inline">
        Trials
        <input
          type="number"
          min={1}
          max={Math.max(1, trials)}
          value={n}
          onInput={(e) => setN(Number((e.target as HTMLInputElement).value))}
        />
      </label>
      <label class="field field--inline">
        At most (minutes)
        <input
          type="number"
          min={0.1}
          step={0.1}
          value={minutes}
          onInput={(e) => setMinutes(Number((e.target as HTMLInputElement).value))}
        />
      </label>
      <label class="field field--inline">
        Round
        <input
          type="number"
          min={0}
          value={round}
          onInput={(e) => setRound(Number((e.target as HTMLInputElement).value))}
        />
      </label>
      <button type="submit" class="button button--small">
        Send to labeling
      </button>
      {note && (
        <span role="status" class="muted">
          {note}
        </span>
      )}
      {failure && (
        <span role="alert" class="error">
          {failure}
        </span>
      )}
    </form>
  );
}
