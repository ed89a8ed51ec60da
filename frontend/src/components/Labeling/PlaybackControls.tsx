import { SPEEDS } from "../../lib/labeling/clock";
import type { LabelingEngine } from "../../lib/labeling/engine";
import type { EngineSnapshot } from "../../lib/labeling/snapshot";

interface Props {
  engine: LabelingEngine | null;
  view: EngineSnapshot;
  ready: boolean;
  nFrames: number;
  fps: number;
  reviewOf: string | null;
}

/** Step, play/pause, speed, "Record corrections" and the frame counter. */
export function PlaybackControls({ engine: eng, view, ready, nFrames, fps, reviewOf }: Props) {
  return (
    <fieldset class="controls" aria-label="Playback" disabled={!ready}>
      <button
        type="button"
        class="button button--quiet"
        aria-label="Step back one frame"
        aria-keyshortcuts=","
        onClick={() => eng?.step(-1)}
      >
        ◀︎|
      </button>
      <button type="button" class="button" aria-keyshortcuts="Space" onClick={() => eng?.togglePlay()}>
        {view.playing ? "Pause" : "Play"}
      </button>
      <button
        type="button"
        class="button button--quiet"
        aria-label="Step forward one frame"
        aria-keyshortcuts="."
        onClick={() => eng?.step(1)}
      >
        |▶︎
      </button>
      <label class="controls__speed">
        Speed{" "}
        <select
          aria-label="Speed"
          value={String(view.speed)}
          onChange={(e) => eng?.setSpeed(Number((e.currentTarget as HTMLSelectElement).value))}
        >
          {SPEEDS.map((s) => (
            <option key={s} value={String(s)}>
              {s}×
            </option>
          ))}
        </select>
      </label>
      {!reviewOf && (
        <label class="controls__check">
          <input
            type="checkbox"
            checked={view.recording}
            onChange={(e) => eng?.setRecording((e.currentTarget as HTMLInputElement).checked)}
          />
          Record corrections
        </label>
      )}
      <span class="controls__pos" aria-live="off">
        Frame <output aria-label="Current frame">{view.frame}</output> / {nFrames - 1} ·{" "}
        {(view.frame / fps).toFixed(2)} s
      </span>
    </fieldset>
  );
}
