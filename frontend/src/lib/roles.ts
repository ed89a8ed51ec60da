// What the user may do in a project, as the server decides it (backend/services/access.py):
// one table here, so a control is disabled with its reason instead of answering 403 after
// the user filled it in.
import type { components } from "../api/schema";

export type Role = components["schemas"]["UserPublic"]["role"];

const RANK: Record<Role, number> = { viewer: 0, annotator: 1, admin: 2 };

/**
 * The role a user acts with in a project: global admins are admins everywhere; everyone else
 * has their membership's role, capped by their account's role; null when not a member.
 */
export function projectRole(account: Role, membership: Role | null | undefined): Role | null {
  if (account === "admin") return "admin";
  if (!membership) return null;
  return RANK[membership] <= RANK[account] ? membership : account;
}

/** The least role each gated action needs (the routes' `minimum`). */
export const NEEDS = {
  /** POST /api/projects/{id}/datasets */
  snapshot: "admin",
  /** the simulator drive socket (/api/projects/{id}/sim-drive) */
  drive: "admin",
  /** POST /api/jobs and /api/grids: annotators train on the project's snapshots too. */
  queueJob: "annotator",
} as const satisfies Record<string, Role>;

export type Action = keyof typeof NEEDS;

const WHAT: Record<Action, string> = {
  snapshot: "make snapshots",
  drive: "record drives in the simulator",
  queueJob: "queue training jobs",
};

const WHO: Record<Role, string> = { admin: "admins", annotator: "annotators and admins", viewer: "everyone" };

/** Null when ``role`` may do ``action``, else the sentence to show beside the disabled control. */
export function deniedReason(role: Role | null, action: Action): string | null {
  const need = NEEDS[action];
  if (role && RANK[role] >= RANK[need]) return null;
  const you = role ? `you are ${role === "viewer" ? "a" : "an"} ${role}` : "you are not a member";
  return `Only project ${WHO[need]} can ${WHAT[action]} (${you} in this project).`;
}
