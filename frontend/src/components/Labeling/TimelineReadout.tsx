import type { TimelineProps } from "./Timeline";

/** The hovered frame's θ, correction and feedback (what the traces show there, in numbers). */
export function Readout({
  frame,
  fps,
  theta,
  correction,
  feedback,
  thetaMaxDeg,
  rangeDeg,
}: TimelineProps & { frame: number | null }) {
  if (frame === null)
    return <span class="timeline__readout muted">Hover the timeline for a frame's θ, c and f</span>;
  const c = correction[frame] as number;
  const f = feedback[frame] as number;
  const th = ((theta[frame] as number) ?? 0) * thetaMaxDeg;
  return (
    <output class="timeline__readout" aria-label="Frame readout">
      frame {frame} · {(frame / fps).toFixed(2)} s · θ {th.toFixed(1)}° · c{" "}
      {Number.isNaN(c) ? "–" : `${(c * rangeDeg).toFixed(1)}°`} · f {Number.isNaN(f) ? "–" : f.toFixed(2)}
    </output>
  );
}
