import { useEffect, useState } from "preact/hooks";
import { projectsApi } from "../../api/projects";
import { errorMessage } from "../../api/errors";
import type { components } from "../../api/schema";

type Settings = components["schemas"]["ProjectSettingsPublic"];
type Camera = components["schemas"]["ProjectCameraPublic"];
type Field = keyof Camera;

/** The inputs, in the order a person reads a camera: size, lens and mount, then training's crop. */
const FIELDS: { name: Field; label: string; step: string }[] = [
  { name: "width", label: "Width (px)", step: "1" },
  { name: "height", label: "Height (px)", step: "1" },
  { name: "hfov_deg", label: "Horizontal field of view (°)", step: "any" },
  { name: "height_m", label: "Height above the road (m)", step: "any" },
  { name: "pitch_deg", label: "Pitch, down (°)", step: "any" },
  { name: "forward_m", label: "Ahead of the rear axle (m)", step: "any" },
  { name: "crop_top", label: "Crop from the top (fraction)", step: "any" },
  { name: "crop_bottom", label: "Crop from the bottom (fraction)", step: "any" },
];

function texts(c: Camera | null | undefined): Record<Field, string> {
  const out = {} as Record<Field, string>;
  for (const f of FIELDS) {
    const v = c?.[f.name];
    out[f.name] = v === null || v === undefined ? "" : String(v);
  }
  return out;
}

/**
 * The project's camera (admins): frame size, geometry and crop, which every import is checked
 * against (GET/PATCH /api/projects/{id}/settings). Empty crop: the network's own.
 */
export function CameraForm({ projectId }: { projectId: number }) {
  const [settings, setSettings] = useState<Settings | null>(null);
  const [values, setValues] = useState<Record<Field, string>>(texts(null));
  const [error, setError] = useState("");
  const [saved, setSaved] = useState("");
  const [busy, setBusy] = useState(false);

  const show = (s: Settings) => {
    setSettings(s);
    setValues(texts(s.camera));
  };

  useEffect(() => {
    void projectsApi
      .settings(projectId)
      .then(({ data, error: e }) => (data ? show(data) : setError(errorMessage(e))));
  }, [projectId]);

  const send = async (camera: Record<string, number | null> | null) => {
    setBusy(true);
    setError("");
    setSaved("");
    const { data, error: e } = await projectsApi.updateSettings(projectId, {
      camera: camera as Settings["camera"],
    });
    setBusy(false);
    if (!data) return setError(errorMessage(e));
    show(data);
    setSaved(camera ? "Camera saved" : "Back to each format's default camera");
  };

  const submit = (ev: Event) => {
    ev.preventDefault();
    const camera: Record<string, number | null> = {};
    for (const f of FIELDS) {
      const t = values[f.name].trim();
      if (t !== "") camera[f.name] = Number(t);
      else if (f.name.startsWith("crop_")) camera[f.name] = null;
    }
    void send(camera);
  };

  const fromFormat = (fmt: string) => settings && setValues(texts(settings.camera_defaults[fmt]));

  return (
    <details class="card">
      <summary>
        <h2 style="display: inline">Camera</h2>{" "}
        {settings &&
          (settings.camera
            ? `${settings.camera.width}×${settings.camera.height}, ${settings.camera.hfov_deg}° wide`
            : "not set: each format's default")}
      </summary>
      <form aria-label="Project camera" onSubmit={submit}>
        <p class="upload__hint">
          Every import is checked against this camera: a frame of another size is refused unless the upload
          asks to resize. Each drive records the camera it was imported with; changing it here does not change
          drives already imported{settings ? ` (${settings.drives} in this project)` : ""}.
        </p>
        <p>
          Start from:{" "}
          {Object.keys(settings?.camera_defaults ?? {}).map((fmt) => (
            <button key={fmt} type="button" class="button button--quiet" onClick={() => fromFormat(fmt)}>
              {fmt}
            </button>
          ))}
        </p>
        <fieldset class="upload__grid" disabled={busy || !settings}>
          {FIELDS.map((f) => (
            <label key={f.name} class="field">
              {f.label}
              <input
                type="number"
                step={f.step}
                value={values[f.name]}
                placeholder={f.name.startsWith("crop_") ? "the network's own" : "the simulator's"}
                onInput={(e) =>
                  setValues({ ...values, [f.name]: (e.currentTarget as HTMLInputElement).value })
                }
              />
            </label>
          ))}
        </fieldset>
        <div class="upload__actions">
          <button type="submit" class="button" disabled={busy || !settings}>
            Save camera
          </button>
          {settings?.camera && (
            <button
              type="button"
              class="button button--quiet"
              disabled={busy}
              onClick={() => void send(null)}
            >
              Use each format's default
            </button>
          )}
        </div>
        {saved && <p role="status">{saved}</p>}
        {error && (
          <p role="alert" class="error-box" aria-label="Camera error">
            {error}
          </p>
        )}
      </form>
    </details>
  );
}
