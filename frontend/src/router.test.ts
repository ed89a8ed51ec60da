import { describe, expect, it } from "vitest";
import { isUnder, safeNext } from "./router";

describe("isUnder", () => {
  it("matches a section and its sub-pages only", () => {
    expect(isUnder("/jobs", "/jobs")).toBe(true);
    expect(isUnder("/jobs/3", "/jobs")).toBe(true);
    expect(isUnder("/jobsx", "/jobs")).toBe(false);
    expect(isUnder("/jobs", "/")).toBe(false);
    expect(isUnder("/", "/")).toBe(true);
  });
});

describe("safeNext", () => {
  it("keeps a local path and refuses anything that leaves the app", () => {
    expect(safeNext("/datasets?x=1")).toBe("/datasets?x=1");
    expect(safeNext("//evil.example")).toBe("/");
    expect(safeNext("https://evil.example")).toBe("/");
    expect(safeNext("/api/auth/me")).toBe("/");
    expect(safeNext(null)).toBe("/");
  });
});
