// Projects and what belongs to the project itself: members, settings, the team's progress,
// feedback settings, bulk assignment and the export.
import type { operations } from "./schema";
import { api, type BodyOf, type QueryOf } from "./client";

const at = (projectId: number) => ({ params: { path: { project_id: projectId } } });

type ExportQuery = NonNullable<operations["export-export_project"]["parameters"]["query"]>;
export type ExportFormat = NonNullable<ExportQuery["format"]>;
export type ExportRows = NonNullable<ExportQuery["rows"]>;

export const projectsApi = {
  list: () => api.GET("/api/projects"),
  create: (body: BodyOf<"/api/projects", "post">) => api.POST("/api/projects", { body }),
  members: (projectId: number) => api.GET("/api/projects/{project_id}/members", at(projectId)),
  setMember: (projectId: number, body: BodyOf<"/api/projects/{project_id}/members", "put">) =>
    api.PUT("/api/projects/{project_id}/members", { ...at(projectId), body }),
  removeMember: (projectId: number, userId: number) =>
    api.DELETE("/api/projects/{project_id}/members/{user_id}", {
      params: { path: { project_id: projectId, user_id: userId } },
    }),
  team: (projectId: number) => api.GET("/api/projects/{project_id}/team", at(projectId)),
  settings: (projectId: number) => api.GET("/api/projects/{project_id}/settings", at(projectId)),
  updateSettings: (projectId: number, body: BodyOf<"/api/projects/{project_id}/settings", "patch">) =>
    api.PATCH("/api/projects/{project_id}/settings", { ...at(projectId), body }),
  feedbackSettings: (projectId: number) =>
    api.GET("/api/projects/{project_id}/feedback-settings", at(projectId)),
  feedbackHistogram: (
    projectId: number,
    query: QueryOf<"/api/projects/{project_id}/feedback-histogram", "get">,
  ) =>
    api.GET("/api/projects/{project_id}/feedback-histogram", {
      params: { path: { project_id: projectId }, query },
    }),
  assign: (projectId: number, body: BodyOf<"/api/projects/{project_id}/assignments", "post">) =>
    api.POST("/api/projects/{project_id}/assignments", { ...at(projectId), body }),
};

/** The download address of a snapshot's export: a plain GET, so the browser streams it to disk. */
export function exportUrl(
  projectId: number,
  datasetId: number,
  format: ExportFormat,
  rows: ExportRows,
): string {
  const q = new URLSearchParams({ dataset_id: String(datasetId), format });
  if (rows !== "aggregated") q.set("rows", rows);
  return `/api/projects/${projectId}/export?${q.toString()}`;
}
