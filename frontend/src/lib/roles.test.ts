import { describe, expect, it } from "vitest";
import { deniedReason, NEEDS, projectRole } from "./roles";

describe("project roles", () => {
  it("caps the membership by the account and makes account admins admins everywhere", () => {
    expect(projectRole("admin", null)).toBe("admin");
    expect(projectRole("annotator", "admin")).toBe("annotator");
    expect(projectRole("annotator", "viewer")).toBe("viewer");
    expect(projectRole("viewer", "annotator")).toBe("viewer");
    expect(projectRole("annotator", undefined)).toBeNull();
  });

  it("agrees with the access matrix: admins snapshot and drive, annotators queue jobs, viewers read", () => {
    expect(NEEDS).toEqual({ snapshot: "admin", drive: "admin", queueJob: "annotator" });
    for (const action of ["snapshot", "drive", "queueJob"] as const)
      expect(deniedReason("admin", action)).toBeNull();
    expect(deniedReason("annotator", "queueJob")).toBeNull();
    expect(deniedReason("annotator", "snapshot")).toBe(
      "Only project admins can make snapshots (you are an annotator in this project).",
    );
    expect(deniedReason("viewer", "queueJob")).toBe(
      "Only project annotators and admins can queue training jobs (you are a viewer in this project).",
    );
    expect(deniedReason(null, "drive")).toMatch(/you are not a member/);
  });
});
