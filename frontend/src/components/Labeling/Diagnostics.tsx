import { droppedFrames } from "../../lib/labeling/engine";
import type { EngineSnapshot } from "../../lib/labeling/snapshot";

export const pct = (x: number) => `${Math.round(x * 100)} %`;

/** Playback diagnostics (late frames, waits, seeks, interpolated frames), folded away. */
export function Diagnostics({ snap }: { snap: EngineSnapshot }) {
  const session = droppedFrames(snap.samples);
  const take = droppedFrames(snap.lastTake);
  return (
    <details class="diagnostics">
      <summary>Playback diagnostics</summary>
      <dl aria-label="Playback diagnostics">
        <dt>Late frames</dt>
        <dd data-testid="late-frames">{snap.lateFrames}</dd>
        <dt>Waits for frames</dt>
        <dd data-testid="stalls">{`${snap.stalls} (${(snap.stalledMs / 1000).toFixed(1)} s)`}</dd>
        <dt>Last seek</dt>
        <dd data-testid="seek-ms">{snap.lastSeekMs === null ? "–" : `${snap.lastSeekMs.toFixed(0)} ms`}</dd>
        <dt>Slowest seek</dt>
        <dd data-testid="max-seek-ms">{`${snap.maxSeekMs.toFixed(0)} ms`}</dd>
        <dt>Interpolated frames (never drawn)</dt>
        <dd data-testid="interpolated">
          {`${pct(session.share)} (${snap.samples.interpolated} of ${snap.samples.recorded}); last take ${pct(take.share)}`}
        </dd>
      </dl>
    </details>
  );
}
