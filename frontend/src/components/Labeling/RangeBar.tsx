import type { LabelingEngine, Range } from "../../lib/labeling/engine";
import { droppedFrames } from "../../lib/labeling/engine";
import type { EngineSnapshot } from "../../lib/labeling/snapshot";
import { pct } from "./Diagnostics";
import type { Edits } from "./useEdits";

interface RangeProps {
  engine: LabelingEngine | null;
  view: EngineSnapshot;
  ready: boolean;
  nFrames: number;
  labeled: number;
  reviewOf: string | null;
  labelRange: () => void;
}

/** The range to label: set, deselect, "Label frames a–b", and how much is labeled. */
export function RangeBar({ engine: eng, view, ready, nFrames, labeled, reviewOf, labelRange }: RangeProps) {
  const sessionDropped = droppedFrames(view.samples);
  return (
    <fieldset class="range" aria-label="Range" disabled={!ready}>
      <button
        type="button"
        class="button button--quiet"
        onClick={() =>
          eng?.setRange({ start: eng.frame, end: Math.max(eng.frame, eng.range?.end ?? nFrames - 1) })
        }
      >
        Range start here
      </button>
      <button
        type="button"
        class="button button--quiet"
        onClick={() => eng?.setRange({ start: Math.min(eng.frame, eng.range?.start ?? 0), end: eng.frame })}
      >
        Range end here
      </button>
      <button
        type="button"
        class="button button--quiet"
        disabled={!view.range}
        onClick={() => eng?.setRange(null)}
      >
        Deselect range
      </button>
      {!reviewOf && (
        <button type="button" class="button" aria-keyshortcuts="R" onClick={labelRange}>
          {view.range ? `Label frames ${view.range.start}–${view.range.end}` : "Label from the start"}
        </button>
      )}
      <span class="muted">
        Labeled {labeled} of {nFrames} frames
      </span>
      {view.samples.recorded > 0 && (
        <span class="muted" aria-label="Interpolated on this page">
          {pct(sessionDropped.share)} interpolated (never drawn) of the {view.samples.recorded} samples
          recorded on this page
        </span>
      )}
    </fieldset>
  );
}

/** Undo the last take, clear the range, undo the last undo or clear; and what it did. */
export function EditBar({ edits, range, ready }: { edits: Edits; range: Range | null; ready: boolean }) {
  const { edit } = edits;
  return (
    <fieldset class="range" aria-label="Undo and clear" disabled={!ready || edit.busy}>
      <button type="button" class="button button--quiet" aria-keyshortcuts="U" onClick={edits.undoTake}>
        Undo last take
      </button>
      <button
        type="button"
        class="button button--quiet"
        aria-keyshortcuts="Delete"
        disabled={!range}
        onClick={edits.clearRange}
      >
        {range ? `Clear labels ${range.start}–${range.end}` : "Clear labels in range"}
      </button>
      <button type="button" class="button button--quiet" aria-keyshortcuts="Shift+U" onClick={edits.undoEdit}>
        Undo last undo/clear
      </button>
      {edit.text && (
        <span
          role={edit.bad ? "alert" : "status"}
          aria-label="Edit result"
          class={edit.bad ? "error" : "muted"}
        >
          {edit.text}
        </span>
      )}
    </fieldset>
  );
}
