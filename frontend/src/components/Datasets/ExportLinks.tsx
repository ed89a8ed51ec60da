import { useState } from "preact/hooks";
import { type ExportFormat as Format, type ExportRows as Rows, exportUrl } from "../../api/projects";
import "./datasets.css";

/** The export's formats (GET /api/projects/{id}/export?format=…), in the README's order. */
export const FORMATS: { id: Format; label: string; perAnnotator: boolean }[] = [
  { id: "csv", label: "CSV", perAnnotator: true },
  { id: "jsonl", label: "JSONL", perAnnotator: true },
  { id: "parquet", label: "Parquet", perAnnotator: true },
  // a WebDataset shard holds one example (image + row) per frame
  { id: "webdataset", label: "WebDataset (.tar with images)", perAnnotator: false },
];

/** Download buttons for a ready snapshot, one per format, with the choice of rows. */
export function ExportLinks({
  projectId,
  datasetId,
  name,
}: {
  projectId: number;
  datasetId: number;
  name: string;
}) {
  const [rows, setRows] = useState<Rows>("aggregated");
  return (
    <section class="card export" aria-labelledby="export-title">
      <h3 id="export-title">Export “{name}”</h3>
      <fieldset class="export__rows">
        <legend>Rows</legend>
        <label class="field field--check">
          <input
            type="radio"
            name="export-rows"
            checked={rows === "aggregated"}
            onChange={() => setRows("aggregated")}
          />
          Aggregated: one row per frame, a c column per annotator
        </label>
        <label class="field field--check">
          <input
            type="radio"
            name="export-rows"
            checked={rows === "annotators"}
            onChange={() => setRows("annotators")}
          />
          Per annotator: one row per label, with its pass id and review status
        </label>
      </fieldset>
      <div class="export__buttons" role="group" aria-label="Download">
        {FORMATS.map((f) =>
          rows === "aggregated" || f.perAnnotator ? (
            <a
              key={f.id}
              class="button button--small"
              href={exportUrl(projectId, datasetId, f.id, rows)}
              download
            >
              {f.label}
            </a>
          ) : (
            <button
              key={f.id}
              type="button"
              class="button button--small"
              disabled
              title="A WebDataset shard holds one example per frame: aggregated rows only"
            >
              {f.label}
            </button>
          ),
        )}
      </div>
      {rows === "annotators" && (
        <p class="muted export__note">
          Per-annotator rows take the current labels of the passes this snapshot chose, at its frames; c_agg
          and f are the snapshot's frozen values.
        </p>
      )}
    </section>
  );
}
