// Labeling passes: the batches of corrections, completion, and their review.
import { api, type BodyOf, type QueryOf } from "./client";

const pass = (passId: number) => ({ params: { path: { pass_id: passId } } });

export const passesApi = {
  postBatch: (passId: number, body: BodyOf<"/api/passes/{pass_id}/batches", "post">, signal?: AbortSignal) =>
    api.POST("/api/passes/{pass_id}/batches", { ...pass(passId), body, signal }),
  complete: (passId: number) => api.POST("/api/passes/{pass_id}/complete", pass(passId)),
  /** The project's completed passes to review. */
  reviews: (projectId: number, query: QueryOf<"/api/projects/{project_id}/reviews", "get"> = {}) =>
    api.GET("/api/projects/{project_id}/reviews", { params: { path: { project_id: projectId }, query } }),
  review: (passId: number, body: BodyOf<"/api/passes/{pass_id}/review", "post">) =>
    api.POST("/api/passes/{pass_id}/review", { ...pass(passId), body }),
  reopen: (passId: number, body: BodyOf<"/api/passes/{pass_id}/reopen", "post">) =>
    api.POST("/api/passes/{pass_id}/reopen", { ...pass(passId), body }),
  history: (passId: number) => api.GET("/api/passes/{pass_id}/history", pass(passId)),
};
