import { type CarFormat as Format, carExportUrl } from "../../api/models";

/** What GET /api/models/{id}/export?format=… gives, in the order a car owner needs them. */
export const CAR_FORMATS: { id: Format; label: string; hint: string }[] = [
  { id: "onnx", label: "ONNX", hint: "a .zip: the .onnx (opset 17) and its sidecar .json" },
  { id: "donkeycar-part", label: "Donkeycar part", hint: "backseat_pilot.py, runs the ONNX" },
  { id: "torchscript", label: "TorchScript", hint: "a .zip: the .ts (torch.jit.load) and its sidecar" },
];

/** Downloads of the model for a car's computer (see the README's Donkeycar section). */
export function CarExport({ modelId }: { modelId: number }) {
  return (
    <section aria-labelledby="car-export-title" style={{ marginTop: "0.8rem" }}>
      <h3 id="car-export-title" style={{ fontSize: "0.95rem", margin: "0 0 0.3rem" }}>
        Run it on a car
      </h3>
      <p class="muted" style={{ margin: "0 0 0.4rem" }}>
        Feed raw camera frames (uint8 N×H×W×3 RGB, the size it was trained on); it returns steering in
        degrees, positive = right. Crop, resize and normalization are inside the file.
      </p>
      <div
        role="group"
        aria-label="Download for a car"
        style={{ display: "flex", gap: "0.4rem", flexWrap: "wrap" }}
      >
        {CAR_FORMATS.map((f) => (
          <a
            key={f.id}
            class="button button--quiet button--small"
            href={carExportUrl(modelId, f.id)}
            title={f.hint}
            download
          >
            {f.label}
          </a>
        ))}
      </div>
    </section>
  );
}
