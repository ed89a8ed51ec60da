// Training jobs, grids of them, and the training options the job form is built from.
import { api, type BodyOf, type QueryOf } from "./client";

const job = (jobId: number) => ({ params: { path: { job_id: jobId } } });

export const jobsApi = {
  list: (query: QueryOf<"/api/jobs", "get">) => api.GET("/api/jobs", { params: { query } }),
  get: (jobId: number) => api.GET("/api/jobs/{job_id}", job(jobId)),
  metrics: (jobId: number, query: QueryOf<"/api/jobs/{job_id}/metrics", "get">) =>
    api.GET("/api/jobs/{job_id}/metrics", { params: { path: { job_id: jobId }, query } }),
  cancel: (jobId: number) => api.POST("/api/jobs/{job_id}/cancel", job(jobId)),
  create: (body: BodyOf<"/api/jobs", "post">) => api.POST("/api/jobs", { body }),
  createGrid: (body: BodyOf<"/api/grids", "post">) => api.POST("/api/grids", { body }),
  trainingOptions: () => api.GET("/api/training-options"),
};
