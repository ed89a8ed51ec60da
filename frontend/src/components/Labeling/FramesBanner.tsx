import type { FrameHealth } from "../../lib/labeling/frames";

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
  health: FrameHealth;
  frame: number;
}) {
  const failing = health.failures > 0;
  if (!buffering && !failing) return null;
  const wait =
    health.retryAt === null ? null : Math.max(0, Math.ceil((health.retryAt - performance.now()) / 1000));
  const why = failing
    ? `Frames unavailable (${health.reason ?? "unknown error"})${wait === null ? "" : `, retrying in ${wait} s`}.`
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
