// Snapshots (datasets) of a project's labels.
import { api, type BodyOf } from "./client";

export const datasetsApi = {
  list: (projectId: number) =>
    api.GET("/api/projects/{project_id}/datasets", { params: { path: { project_id: projectId } } }),
  create: (projectId: number, body: BodyOf<"/api/projects/{project_id}/datasets", "post">) =>
    api.POST("/api/projects/{project_id}/datasets", { params: { path: { project_id: projectId } }, body }),
  histogram: (datasetId: number, bins: number) =>
    api.GET("/api/datasets/{dataset_id}/histogram", {
      params: { path: { dataset_id: datasetId }, query: { bins } },
    }),
};
