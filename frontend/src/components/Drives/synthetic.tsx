// The synthetic backseat driver as an annotator: the drive list's button and the badge that
// marks its labels wherever they show (queue, team dashboard, agreement, users).
import { drivesApi } from "../../api/drives";
import { errorMessage } from "../../api/errors";
import type { DrivePublic } from "../../lib/drives/upload";

/** Whether the synthetic driver can label the drive: it was recorded in the built-in simulator. */
export function isSimulated(d: DrivePublic): boolean {
  return typeof (d.meta as Record<string, unknown> | undefined)?.track === "string";
}

/** Has the synthetic backseat driver label every frame; resolves with its pass, throws the server's reason. */
export async function labelWithSyntheticDriver(driveId: number): Promise<{ id: number }> {
  const r = await drivesApi.syntheticLabels(driveId);
  if (!r.data) throw new Error(errorMessage(r.error, `HTTP ${r.response.status}`));
  return r.data;
}

export function SyntheticBadge() {
  return (
    <span class="badge" title="Labels by the synthetic backseat driver (backseat.sim.labeler), not a person">
      synthetic
    </span>
  );
}
