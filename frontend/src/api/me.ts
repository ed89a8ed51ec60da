// The signed-in user's own things: their queue, input settings, page settings, drive-along tasks.
import { api, type BodyOf } from "./client";

export const meApi = {
  queue: () => api.GET("/api/me/queue"),
  inputSettings: () => api.GET("/api/me/input-settings"),
  saveInputSettings: (body: BodyOf<"/api/me/input-settings", "put">) =>
    api.PUT("/api/me/input-settings", { body }),
  settings: () => api.GET("/api/me/settings"),
  saveSettings: (body: BodyOf<"/api/me/settings", "put">) => api.PUT("/api/me/settings", { body }),
  driveAlongTasks: () => api.GET("/api/me/drive-along-tasks"),
};
