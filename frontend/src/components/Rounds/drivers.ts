// Who "Start next round" offers as a round's labelers and drive-along drivers.
import type { components } from "../../api/schema";

type Member = components["schemas"]["MemberPublic"];
type User = components["schemas"]["UserPublic"];

export interface Choice {
  user_id: number;
  username: string;
}

/**
 * The people a round may name (backend/services/round_chain.py takes anyone whose role in the
 * project is annotator or admin): the project's members who are not viewers, and the signed-in
 * user when a global admin, whose role in every project is admin (backend/services/access.py
 * project_role) whether or not they are a member, or a member with a lower role.
 */
export function roundPeople(members: Member[], me: User | null): Choice[] {
  const admin = me?.role === "admin" && me.is_active;
  const people = members
    .filter((m) => m.role !== "viewer" || (admin && m.user_id === me.id))
    .map(({ user_id, username }) => ({ user_id, username }));
  if (admin && !people.some((p) => p.user_id === me.id))
    people.push({ user_id: me.id, username: me.username });
  return people;
}
