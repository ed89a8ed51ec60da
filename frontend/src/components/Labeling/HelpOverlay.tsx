import { useEffect, useRef } from "preact/hooks";

interface Props {
  open: boolean;
  onClose: () => void;
}

export const SHORTCUTS: [string, string][] = [
  ["Space", "Play / pause"],
  [
    "← / →",
    "While playing: steer the correction left / right (ramps while held, back to 0 on release). Paused: step one frame",
  ],
  [", / .", "Step one frame back / forward"],
  ["[ / ]", "Slower / faster (0.25× to 2×)"],
  ["Home / End", "First / last frame"],
  ["R", "Label the selected range (again)"],
  ["U", "Undo the last take: its frames go back to their previous labels"],
  ["Delete", "Clear your labels on the selected range"],
  ["Shift + U", "Undo the last undo or clear"],
  [
    "+ / − / 0",
    "Timeline: zoom in / out around the playhead, whole drive (or the wheel over the timeline; shift-wheel pans)",
  ],
  ["?", "This help"],
];

/** A short help overlay, as a modal <dialog>. */
export function HelpOverlay({ open, onClose }: Props) {
  const ref = useRef<HTMLDialogElement>(null);
  useEffect(() => {
    const d = ref.current;
    if (!d) return;
    if (open && !d.open) d.showModal();
    if (!open && d.open) d.close();
  }, [open]);
  return (
    <dialog ref={ref} class="dialog" aria-labelledby="help-title" onClose={onClose}>
      <h2 id="help-title">Labeling help</h2>
      <p>
        Hold the stick toward where the car <em>should</em> steer more; leave it centred while the driver is
        doing fine. Every frame you play through gets one correction.
      </p>
      <table class="shortcuts">
        <tbody>
          {SHORTCUTS.map(([key, what]) => (
            <tr key={key}>
              <th scope="row">
                <kbd>{key}</kbd>
              </th>
              <td>{what}</td>
            </tr>
          ))}
        </tbody>
      </table>
      <p class="muted">
        Shift-drag on the timeline to select a range; drag the wheel with the mouse or a finger.
      </p>
      <button type="button" class="button" onClick={onClose}>
        Close
      </button>
    </dialog>
  );
}
