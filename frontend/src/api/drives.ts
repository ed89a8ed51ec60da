// Drives: the list and import, one drive's telemetry, frames and thumbnails, its labels
// (with undo and clear), passes, feedback, agreement, assignments and synthetic labels.
import { api, type BodyOf, type QueryOf } from "./client";

const drive = (driveId: number) => ({ params: { path: { drive_id: driveId } } });
type ProjectDrives = "/api/projects/{project_id}/drives";

export const drivesApi = {
  formats: () => api.GET("/api/drive-formats"),
  list: (projectId: number, query: QueryOf<ProjectDrives, "get"> = {}) =>
    api.GET("/api/projects/{project_id}/drives", { params: { path: { project_id: projectId }, query } }),
  /**
   * The import as an NDJSON progress stream (?stream=true), sent by `fetch` (an
   * XMLHttpRequest adapter that counts the upload's bytes: lib/drives/upload.ts).
   */
  upload: (
    projectId: number,
    form: FormData,
    fetch: (r: Request) => Promise<Response>,
    signal?: AbortSignal,
  ) =>
    api.POST("/api/projects/{project_id}/drives", {
      params: { path: { project_id: projectId }, query: { stream: true } },
      body: form as never,
      bodySerializer: (b) => b as unknown as FormData,
      parseAs: "stream",
      fetch,
      signal,
    }),
  get: (driveId: number) => api.GET("/api/drives/{drive_id}", drive(driveId)),
  remove: (driveId: number) => api.DELETE("/api/drives/{drive_id}", drive(driveId)),
  restore: (driveId: number) => api.POST("/api/drives/{drive_id}/restore", drive(driveId)),
  frames: (driveId: number, start: number, count: number) =>
    api.GET("/api/drives/{drive_id}/frames", {
      params: { path: { drive_id: driveId }, query: { start, count } },
    }),
  chunks: (driveId: number) => api.GET("/api/drives/{drive_id}/chunks", drive(driveId)),
  chunk: (driveId: number, chunk: number, signal: AbortSignal) =>
    api.GET("/api/drives/{drive_id}/chunks/{chunk}", {
      params: { path: { drive_id: driveId, chunk } },
      parseAs: "arrayBuffer",
      signal,
    }),
  labels: (driveId: number) => api.GET("/api/drives/{drive_id}/labels", drive(driveId)),
  editLabels: (driveId: number, body: BodyOf<"/api/drives/{drive_id}/labels/edits", "post">) =>
    api.POST("/api/drives/{drive_id}/labels/edits", { ...drive(driveId), body }),
  takes: (driveId: number) => api.GET("/api/drives/{drive_id}/labels/takes", drive(driveId)),
  undoEdit: (driveId: number) => api.POST("/api/drives/{drive_id}/labels/undo", drive(driveId)),
  feedback: (driveId: number) => api.GET("/api/drives/{drive_id}/feedback", drive(driveId)),
  /** The caller's passes of the drive. */
  myPasses: (driveId: number) =>
    api.GET("/api/drives/{drive_id}/passes", {
      params: { path: { drive_id: driveId }, query: { mine: true } },
    }),
  openPass: (driveId: number, body: BodyOf<"/api/drives/{drive_id}/passes", "post">) =>
    api.POST("/api/drives/{drive_id}/passes", { ...drive(driveId), body }),
  agreement: (driveId: number, maxPoints: number) =>
    api.GET("/api/drives/{drive_id}/agreement", {
      params: { path: { drive_id: driveId }, query: { max_points: maxPoints } },
    }),
  assignments: (driveId: number) => api.GET("/api/drives/{drive_id}/assignments", drive(driveId)),
  assign: (driveId: number, userId: number) =>
    api.POST("/api/drives/{drive_id}/assignments", { ...drive(driveId), body: { user_id: userId } }),
  unassign: (driveId: number, userId: number) =>
    api.DELETE("/api/drives/{drive_id}/assignments/{user_id}", {
      params: { path: { drive_id: driveId, user_id: userId } },
    }),
  syntheticLabels: (driveId: number) => api.POST("/api/drives/{drive_id}/synthetic-labels", drive(driveId)),
};
