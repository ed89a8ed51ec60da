// Trained models, their evaluations and the leaderboard.
import { api, type BodyOf } from "./client";
import type { operations } from "./schema";

export type CarFormat = NonNullable<
  NonNullable<operations["models-export_model"]["parameters"]["query"]>["format"]
>;

const model = (modelId: number) => ({ params: { path: { model_id: modelId } } });

export const modelsApi = {
  list: (projectId: number) => api.GET("/api/models", { params: { query: { project_id: projectId } } }),
  get: (modelId: number) => api.GET("/api/models/{model_id}", model(modelId)),
  evaluations: (modelId: number) => api.GET("/api/models/{model_id}/evaluations", model(modelId)),
  /** The leaderboard of one project, or of every project the user is a member of. */
  leaderboard: (projectId?: number) =>
    api.GET("/api/leaderboard", { params: { query: projectId ? { project_id: projectId } : {} } }),
  /** Drives the model's evaluation trials into the project's drives (to label). */
  rollouts: (evaluationId: number, body: BodyOf<"/api/evaluations/{evaluation_id}/rollouts", "post">) =>
    api.POST("/api/evaluations/{evaluation_id}/rollouts", {
      params: { path: { evaluation_id: evaluationId } },
      body,
    }),
};

/** The model's weights file, for an <a href> download. */
export function artifactUrl(modelId: number): string {
  return `/api/models/${modelId}/artifact`;
}

/** The download address of a model's export for a car: a plain GET the browser saves. */
export function carExportUrl(modelId: number, format: CarFormat): string {
  return `/api/models/${modelId}/export?${new URLSearchParams({ format }).toString()}`;
}
