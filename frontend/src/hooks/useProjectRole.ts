import { projectsApi } from "../api/projects";
import { projectRole, type Role } from "../lib/roles";
import { useLoad } from "./useLoad";
import { useSession } from "./session";

/**
 * The signed-in user's role in a project: their account's role from /api/auth/me, capped by
 * their membership there (GET /api/projects/{id}/members, which every member may read).
 * `undefined` while it is being read, so controls are not flashed as disabled.
 */
export function useProjectRole(projectId: number | null | undefined): Role | null | undefined {
  const { state } = useSession();
  const user = state.status === "authenticated" ? state.user : null;
  const needMembers = !!user && user.role !== "admin" && !!projectId;
  const members = useLoad(
    async () =>
      needMembers && projectId ? projectsApi.members(projectId) : { data: undefined, error: undefined },
    [needMembers, projectId],
  );
  if (!user || !projectId) return undefined;
  if (user.role === "admin") return "admin";
  if (members.loading && !members.data) return undefined;
  const mine = members.data?.items.find((m) => m.user_id === user.id);
  return projectRole(user.role, mine?.role);
}
