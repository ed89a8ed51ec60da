// Driving the simulator on the Drive page: its options, a drive-along task, and the socket.
import { api } from "./client";

export const simDriveApi = {
  options: () => api.GET("/api/sim-drive/options"),
  task: (taskId: number) =>
    api.GET("/api/drive-along-tasks/{task_id}", { params: { path: { task_id: taskId } } }),
};

/** The simulator socket's address for the page at `loc` (ws: or wss: as the page is served). */
export function simDriveSocketUrl(
  loc: { protocol: string; host: string },
  projectId: number,
  query: URLSearchParams,
): string {
  const scheme = loc.protocol === "https:" ? "wss" : "ws";
  return `${scheme}://${loc.host}/api/projects/${projectId}/sim-drive?${query.toString()}`;
}
