// Labeling-page calls beside lib/labeling/client.ts: the timeline's thumbnail strip and
// marking a pass complete. Over the shared typed client like everything else.
import { api } from "../../api/client";
import { errorMessage } from "../../api/errors";
import type { ThumbStrip } from "./thumbnails";

/** The drive's thumbnail strip from its chunk index (null: telemetry-only or no strip). */
export async function thumbnailStrip(driveId: number): Promise<ThumbStrip | null> {
  const r = await api.GET("/api/drives/{drive_id}/chunks", { params: { path: { drive_id: driveId } } });
  const t = r.data?.thumbnails;
  return t && t.count > 0 ? { url: t.url, every: t.every, count: t.count, width: t.width, height: t.height } : null;
}

/** When the caller last completed a pass of this drive (ISO time), or null. */
export async function completedAt(driveId: number): Promise<string | null> {
  const r = await api.GET("/api/drives/{drive_id}/passes", { params: { path: { drive_id: driveId }, query: { mine: true } } });
  const done = (r.data?.items ?? []).map((p) => p.completed_at).filter((t): t is string => !!t);
  return done.sort().at(-1) ?? null;
}

/** Marks the pass complete: the drive counts as done in the queue and on the team dashboard. */
export async function completePass(passId: number): Promise<string> {
  const r = await api.POST("/api/passes/{pass_id}/complete", { params: { path: { pass_id: passId } } });
  if (!r.data) throw new Error(errorMessage(r.error, `HTTP ${r.response.status}`));
  return r.data.completed_at ?? new Date().toISOString();
}
