import { describe, expect, it } from "vitest";
import { type FieldSpec, gridSize, initialValues, toConfig } from "./trainingForm";

describe("the training form's values", () => {
  const field = (name: string, kind: string, extra: Partial<FieldSpec> = {}) =>
    ({ name, kind, default: null, optional: false, description: "", ...extra }) as FieldSpec;
  const fields = [
    field("lr", "number", { optional: true }),
    field("epochs", "integer", { default: 10 }),
    field("loss", "string", { default: "ours" }),
    field("augment", "boolean", { default: true }),
    field("device", "string", { default: "cpu" }),
  ];

  it("sends numbers as numbers, an empty optional field as null and leaves out hidden ones", () => {
    const values = { ...initialValues(fields), epochs: "3" };
    expect(toConfig(fields, values)).toEqual({ lr: null, epochs: 3, loss: "ours", augment: true });
  });

  it("leaves an emptied required field to the server's default", () => {
    expect(toConfig(fields, { ...initialValues(fields), epochs: "" })).not.toHaveProperty("epochs");
  });

  it("counts a grid's jobs as every combination of its axes", () => {
    const grid = { on: true, seeds: "0, 1, 2", alphas: "0, 1", lrs: "0.001" };
    expect(gridSize(grid)).toBe(6);
    expect(gridSize({ ...grid, on: false })).toBe(1);
  });
});
