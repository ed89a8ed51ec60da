import { describe, expect, it } from "vitest";
import { roundPeople } from "./drivers";

const me = {
  id: 1,
  username: "root",
  role: "admin" as const,
  is_active: true,
  imported: false,
  synthetic: false,
};
const members = [
  { user_id: 2, username: "ann", role: "annotator" as const },
  { user_id: 3, username: "vic", role: "viewer" as const },
];

describe("who a round may name", () => {
  it("offers a global admin who is not a member of the project", () => {
    expect(roundPeople(members, me)).toEqual([
      { user_id: 2, username: "ann" },
      { user_id: 1, username: "root" },
    ]);
  });

  it("offers a global admin listed with a viewer's membership, once", () => {
    const listed = [...members, { user_id: 1, username: "root", role: "viewer" as const }];
    expect(roundPeople(listed, me).map((p) => p.username)).toEqual(["ann", "root"]);
  });

  it("never offers viewers, nor adds an annotator who is not a member", () => {
    expect(roundPeople(members, { ...me, role: "annotator" }).map((p) => p.username)).toEqual(["ann"]);
    expect(roundPeople(members, null).map((p) => p.username)).toEqual(["ann"]);
  });
});
