import { describe, expect, it } from "vitest";
import { exportUrl } from "../../api/projects";
import { FORMATS } from "./ExportLinks";

describe("snapshot export links", () => {
  it("asks the export for the snapshot's rows in each format", () => {
    expect(FORMATS.map((f) => f.id)).toEqual(["csv", "jsonl", "parquet", "webdataset"]);
    expect(exportUrl(3, 7, "parquet", "aggregated")).toBe(
      "/api/projects/3/export?dataset_id=7&format=parquet",
    );
    expect(exportUrl(3, 7, "csv", "annotators")).toBe(
      "/api/projects/3/export?dataset_id=7&format=csv&rows=annotators",
    );
  });

  it("offers per-annotator rows in every format but the WebDataset shard", () => {
    expect(FORMATS.filter((f) => !f.perAnnotator).map((f) => f.id)).toEqual(["webdataset"]);
  });
});
