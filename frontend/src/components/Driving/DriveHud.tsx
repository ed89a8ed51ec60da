import type { Ref } from "preact";
import type { Pilot } from "../../lib/driving/protocol";
import type { Hud } from "./useDriveInput";

/** The Drive page's numbers beside the frame. Who steers is written by the frame drawing itself
 * (into `steererEl`), so it never disagrees with the frame shown. */
export function DriveHud({
  hud,
  along,
  thetaMaxDeg,
  steererEl,
}: {
  hud: Hud;
  along: boolean;
  thetaMaxDeg: number;
  steererEl: Ref<HTMLElement>;
}) {
  const thetaDeg = hud.theta * thetaMaxDeg;
  return (
    <dl class="drive__hud">
      <dt>Time</dt>
      <dd aria-label="Drive time">{hud.t.toFixed(1)} s</dd>
      <dt>Frame</dt>
      <dd aria-label="Frame">{hud.k}</dd>
      <dt>Stick</dt>
      <dd aria-label="Stick">{hud.stick.toFixed(2)}</dd>
      {along && (
        <>
          <dt>Steering</dt>
          {/* no children: its text is set with each frame drawn, outside the render */}
          <dd aria-label="Who steers" ref={steererEl} />
          <dt>Model asks</dt>
          <dd>{hud.modelTheta === null ? "–" : `${(hud.modelTheta * thetaMaxDeg).toFixed(1)}°`}</dd>
        </>
      )}
      <dt>Wheels</dt>
      <dd>{thetaDeg.toFixed(1)}°</dd>
      <dt>Input → frame p95</dt>
      <dd aria-label="Latency p95">{hud.p95 === null ? "–" : `${hud.p95.toFixed(0)} ms`}</dd>
      <dt>Frames shown late</dt>
      <dd>{hud.late} (recorded at their time all the same)</dd>
      {along && (
        <>
          <dt>Takeover → frame p95</dt>
          <dd aria-label="Takeover latency p95">
            {hud.takeoverP95 === null ? "–" : `${hud.takeoverP95.toFixed(0)} ms`}
          </dd>
        </>
      )}
    </dl>
  );
}

/** How to drive (along): who steers and the takeover rule in force (the server's, from its hello). */
export function DriveHelp({
  along,
  pilot,
  threshold,
  holdS,
  button,
  track,
  seed,
}: {
  along: boolean;
  pilot: Pilot | null;
  threshold: number;
  holdS: number;
  button: number;
  track: string;
  seed: number;
}) {
  if (!along)
    return (
      <p class="muted">
        Steer with the gamepad (full stick = full lock) or hold ← →. Space: start, pause, resume. Track{" "}
        {track}, seed {seed}.
      </p>
    );
  const who = pilot
    ? `${pilot.name} (model #${pilot.id}${pilot.round !== null ? `, round ${pilot.round}` : ""})`
    : "The model";
  return (
    <p class="muted">
      {who} steers. Take the wheel by pushing the stick past {(threshold * 100).toFixed(0)} % or holding
      button {button} (Shift on the keyboard); let go and the model steers again after {holdS} s. Smaller
      stick moves are recorded as corrections, not applied. Space: start, pause, resume. Track {track}, seed{" "}
      {seed}.
    </p>
  );
}
