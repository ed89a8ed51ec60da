import { describe, expect, it } from "vitest";
import { carExportUrl } from "../../api/models";
import { CAR_FORMATS } from "./CarExport";

describe("car export links", () => {
  it("offers every export format the API serves, each once", () => {
    expect(CAR_FORMATS.map((f) => f.id).sort()).toEqual(["donkeycar-part", "onnx", "torchscript"]);
  });
  it("builds the API's download address", () => {
    expect(carExportUrl(7, "onnx")).toBe("/api/models/7/export?format=onnx");
    expect(carExportUrl(7, "donkeycar-part")).toBe("/api/models/7/export?format=donkeycar-part");
  });
});
