import { useSecondsLeft } from "../../hooks/useSecondsLeft";
import type { FrameHealth } from "../../lib/labeling/frames";

const perfNow = () => performance.now(); // the frame cache's retryAt clock
const NO_FAILURES: FrameHealth = { failures: 0, reason: null, retryAt: null };

/**
 * Says loudly that playback waits for frames (and that nothing is recorded meanwhile), or
 * that frames cannot be fetched: apart from the save badge, which is about corrections.
 */
export function FramesBanner({
  buffering,
  health,
  frame,
}: {
  buffering: boolean;
  /** Null for a telemetry-only drive (no frames to fetch). */
  health: FrameHealth | null;
  frame: number;
}) {
  const h = health ?? NO_FAILURES;
  const failing = h.failures > 0;
  const wait = useSecondsLeft(failing ? h.retryAt : null, perfNow);
  if (!buffering && !failing) return null;
  const why = failing
    ? `Frames unavailable (${h.reason ?? "unknown error"})${wait === null ? "" : `, retrying in ${wait} s`}.`
    : "Loading frames…";
  const what = buffering
    ? ` Playback is paused on frame ${frame} and no corrections are recorded until the frames are back; it goes on by itself.`
    : "";
  return (
    <p
      role="alert"
      aria-label="Frames"
      class={`frames-banner${failing ? " frames-banner--bad" : ""}`}
      data-state={failing ? "unavailable" : "loading"}
    >
      {why}
      {what}
    </p>
  );
}
