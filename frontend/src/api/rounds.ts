// Rounds: train, evaluate, send to labeling, again.
import { api, type BodyOf } from "./client";

export const roundsApi = {
  list: (projectId: number) =>
    api.GET("/api/projects/{project_id}/rounds", { params: { path: { project_id: projectId } } }),
  start: (projectId: number, body: BodyOf<"/api/projects/{project_id}/rounds", "post">) =>
    api.POST("/api/projects/{project_id}/rounds", { params: { path: { project_id: projectId } }, body }),
  cancel: (roundId: number) =>
    api.POST("/api/rounds/{round_id}/cancel", { params: { path: { round_id: roundId } } }),
};
