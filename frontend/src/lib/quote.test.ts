import { describe, expect, it } from "vitest";
import { quoted } from "./quote";

describe("quoted", () => {
  it("ends a sent-back comment with one period", () => {
    expect(quoted("Redo frames 10-40.")).toBe("“Redo frames 10-40.”");
    expect(quoted("redo the curve ")).toBe("“redo the curve”.");
    expect(quoted("Why?")).toBe("“Why?”");
  });
});
