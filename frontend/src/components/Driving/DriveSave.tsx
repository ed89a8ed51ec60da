import { useState } from "preact/hooks";
import type { DriveState } from "../../lib/driving/protocol";
import { Link } from "../Link/Link";

export interface SavedDrive {
  id: number;
  name: string;
  n_frames: number;
}

/** Save the drive (a drive-along needs no kind: it is the model's drive, saved with your labels). */
export function DriveSave({
  along,
  kinds,
  state,
  saved,
  onSave,
  initialKind,
}: {
  along: boolean;
  kinds: { id: string; label: string }[];
  state: DriveState;
  saved: SavedDrive | null;
  onSave: (kind: string, name: string) => void;
  initialKind: string;
}) {
  const [kind, setKind] = useState(initialKind);
  const [name, setName] = useState("");
  const canSave = (state === "paused" || state === "ended") && !saved;
  return (
    <>
      <form
        class="card drive__save"
        aria-label="Save the drive"
        onSubmit={(e) => {
          e.preventDefault();
          onSave(kind, name);
        }}
      >
        {!along && (
          <label class="field">
            Kind
            <select value={kind} onChange={(e) => setKind((e.target as HTMLSelectElement).value)}>
              {kinds.map((k) => (
                <option key={k.id} value={k.id}>
                  {k.label}
                </option>
              ))}
            </select>
          </label>
        )}
        <label class="field">
          Name
          <input
            value={name}
            maxLength={200}
            placeholder={along ? "(default: model, track and seed)" : "(default: kind, track and seed)"}
            onInput={(e) => setName((e.target as HTMLInputElement).value)}
          />
        </label>
        <button type="submit" class="button" disabled={!canSave}>
          {state === "saving" ? "Saving…" : "Save drive"}
        </button>
        {!canSave && !saved && <span class="muted">Pause or finish the drive to save it.</span>}
      </form>
      {saved && (
        <p role="status" aria-label="Saved drive">
          Saved as drive #{saved.id} “{saved.name}” ({saved.n_frames} frames
          {along ? ", with your labels" : ""}). <Link href={`/label/${saved.id}`}>Label it</Link>
        </p>
      )}
    </>
  );
}
