import { useEffect, useRef, useState } from "preact/hooks";
import { type InputSettings, mapAxis } from "../../lib/labeling/mapping";
import { setInputSettings } from "../../lib/labeling/input";
import { Meter } from "./InputMeter";
import { useInputSnapshot } from "./useInputSnapshot";

interface Props {
  open: boolean;
  settings: InputSettings;
  onClose: () => void;
  onSave: (settings: InputSettings) => Promise<string | null>;
  /** Show the drive-along takeover settings (the Drive page). */
  takeover?: boolean;
}

type Step = null | "center" | "left" | "right";

/** A number field's value as typed, or null while it is empty or not a number (the draft keeps its value). */
function numberOf(e: Event): number | null {
  const raw = (e.currentTarget as HTMLInputElement).value;
  const v = Number(raw);
  return raw.trim() === "" || !Number.isFinite(v) ? null : v;
}
const STEPS: Record<Exclude<Step, null>, string> = {
  center: "Let go of the stick (or wheel) so it rests in the centre, then press Next.",
  left: "Hold it fully to the LEFT, then press Next.",
  right: "Hold it fully to the RIGHT, then press Finish.",
};

/** Choose the device and axis, invert, dead zone, gain and range; calibrate; saved per annotator on the server. */
export function InputSettingsDialog({ open, settings, onClose, onSave, takeover = false }: Props) {
  const ref = useRef<HTMLDialogElement>(null);
  const [draft, setDraft] = useState(settings);
  const [step, setStep] = useState<Step>(null);
  const [error, setError] = useState<string | null>(null);
  const [saving, setSaving] = useState(false);
  const live = useInputSnapshot(20, open);

  useEffect(() => {
    const d = ref.current;
    if (!d) return;
    if (open && !d.open) {
      setDraft(settings);
      setStep(null);
      setError(null);
      d.showModal();
    }
    if (!open && d.open) d.close();
  }, [open, settings]);

  // The draft drives the live input while the dialog is open, so the preview is what labeling will get;
  // closing hands the input back to the settings in force then (the saved ones after a save, read
  // through a ref: the effect's own `settings` would be those from before the save).
  const current = useRef(settings);
  current.current = settings;
  useEffect(() => {
    if (!open) return;
    setInputSettings(draft);
    return () => setInputSettings(current.current);
  }, [open, draft]);

  const set = <K extends keyof InputSettings>(key: K, value: InputSettings[K]) =>
    setDraft({ ...draft, [key]: value });
  const raw = live.rawAxes[draft.axis] ?? 0;

  const nextStep = () => {
    const cal = { ...draft.calibration };
    if (step === "center") {
      cal.center = raw;
      setStep("left");
    } else if (step === "left") {
      cal.min = raw;
      setStep("right");
    } else if (step === "right") {
      cal.max = raw;
      setStep(null);
      if (!(cal.min < cal.center && cal.center < cal.max)) {
        setError(
          `Calibration needs left < centre < right on axis ${draft.axis}, got ${cal.min.toFixed(2)}, ` +
            `${cal.center.toFixed(2)}, ${cal.max.toFixed(2)}; try "Invert" or another axis, then calibrate again.`,
        );
        return;
      }
      setError(null);
    }
    setDraft({ ...draft, calibration: cal });
  };

  const save = async () => {
    setSaving(true);
    const message = await onSave(draft);
    setSaving(false);
    if (message) setError(message);
    else onClose();
  };

  const pads = live.gamepads;
  return (
    <dialog ref={ref} class="dialog dialog--wide" aria-labelledby="input-title" onClose={onClose}>
      <h2 id="input-title">Input settings</h2>
      <div class="form-grid">
        <label for="in-device">Device</label>
        <select
          id="in-device"
          value={draft.deviceId ?? ""}
          onChange={(e) => set("deviceId", (e.currentTarget as HTMLSelectElement).value || null)}
        >
          <option value="">First connected gamepad</option>
          {pads.map((p) => (
            <option key={p.index} value={p.id}>
              {p.id}
            </option>
          ))}
          {draft.deviceId && !pads.some((p) => p.id === draft.deviceId) && (
            <option value={draft.deviceId}>{draft.deviceId} (not connected)</option>
          )}
        </select>

        <label for="in-axis">Axis</label>
        <select
          id="in-axis"
          value={draft.axis}
          onChange={(e) => set("axis", Number((e.currentTarget as HTMLSelectElement).value))}
        >
          {Array.from({ length: Math.max(4, live.rawAxes.length) }, (_, i) => (
            <option key={i} value={i}>
              Axis {i}
              {live.rawAxes[i] !== undefined ? ` (now ${(live.rawAxes[i] as number).toFixed(2)})` : ""}
            </option>
          ))}
        </select>

        <label for="in-invert">Invert</label>
        <input
          id="in-invert"
          type="checkbox"
          checked={draft.invert}
          onChange={(e) => set("invert", (e.currentTarget as HTMLInputElement).checked)}
        />

        <label for="in-dead">Dead zone</label>
        <span>
          <input
            id="in-dead"
            type="range"
            min="0"
            max="0.5"
            step="0.01"
            value={draft.deadZone}
            onInput={(e) => set("deadZone", Number((e.currentTarget as HTMLInputElement).value))}
          />{" "}
          {(draft.deadZone * 100).toFixed(0)} %
        </span>

        <label for="in-gain">Gain</label>
        <span>
          <input
            id="in-gain"
            type="range"
            min="0.25"
            max="4"
            step="0.05"
            value={draft.gain}
            onInput={(e) => set("gain", Number((e.currentTarget as HTMLInputElement).value))}
          />{" "}
          {draft.gain.toFixed(2)}×
        </span>

        <label for="in-range">Device range (°)</label>
        <input
          id="in-range"
          type="number"
          min="1"
          max="90"
          step="0.5"
          value={draft.rangeDeg}
          onChange={(e) => set("rangeDeg", Number((e.currentTarget as HTMLInputElement).value) || 22)}
        />

        <label for="in-ramp">Arrow-key ramp (range/s)</label>
        <input
          id="in-ramp"
          type="number"
          min="0.1"
          max="20"
          step="0.1"
          value={draft.keyRampPerS}
          onChange={(e) => set("keyRampPerS", Number((e.currentTarget as HTMLInputElement).value) || 2)}
        />
      </div>

      {takeover && (
        <fieldset class="form-grid" aria-label="Drive-along takeover">
          <legend>Drive-along takeover (from the next drive-along)</legend>
          <label for="in-threshold">Takeover threshold (% of full stick)</label>
          <input
            id="in-threshold"
            type="number"
            min="1"
            max="99"
            step="1"
            value={Math.round(draft.takeoverThreshold * 100)}
            onInput={(e) => {
              const v = numberOf(e);
              if (v !== null && v > 0) set("takeoverThreshold", v / 100);
            }}
          />
          <label for="in-hold">Hand back after (s)</label>
          <input
            id="in-hold"
            type="number"
            min="0"
            max="5"
            step="0.1"
            value={draft.takeoverHoldS}
            onInput={(e) => {
              const v = numberOf(e);
              if (v !== null) set("takeoverHoldS", v);
            }}
          />
          <label for="in-button">Takeover button</label>
          <input
            id="in-button"
            type="number"
            min="0"
            max="31"
            step="1"
            value={draft.takeoverButton}
            onInput={(e) => {
              const v = numberOf(e);
              if (v !== null) set("takeoverButton", Math.round(v));
            }}
          />
        </fieldset>
      )}

      <section class="calibration" aria-labelledby="cal-title">
        <h3 id="cal-title">Calibration</h3>
        <p class="muted">
          Raw axis {draft.axis}: left {draft.calibration.min.toFixed(2)}, centre{" "}
          {draft.calibration.center.toFixed(2)}, right {draft.calibration.max.toFixed(2)}
          {pads.length === 0 && " — no gamepad connected: press a button on it to wake it up"}
        </p>
        <Meter label="Raw axis value" value={raw} />
        <Meter
          label="Correction after the mapping"
          value={live.raw === null ? live.value : mapAxis(raw, draft)}
        />
        {step ? (
          <p role="status" class="calibration__step">
            {STEPS[step]}{" "}
            <button type="button" class="button" onClick={nextStep}>
              {step === "right" ? "Finish" : "Next"}
            </button>
          </p>
        ) : (
          <button type="button" class="button button--quiet" onClick={() => setStep("center")}>
            Calibrate
          </button>
        )}
      </section>

      {error && (
        <p role="alert" class="error">
          {error}
        </p>
      )}
      <div class="dialog__actions">
        <button type="button" class="button button--quiet" onClick={onClose}>
          Cancel
        </button>
        <button type="button" class="button" disabled={saving} onClick={() => void save()}>
          Save settings
        </button>
      </div>
    </dialog>
  );
}
