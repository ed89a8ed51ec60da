// The service's components (database, broker, storage, workers).
import { api } from "./client";

export const healthApi = {
  get: () => api.GET("/api/health"),
};
