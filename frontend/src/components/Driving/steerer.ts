// Who has the wheel, as the Drive page shows it.
import type { Steerer } from "../../lib/driving/protocol";

export function steererText(who: Steerer | null | undefined): string {
  return who === "person" ? "You" : who === "model" ? "Model" : "–";
}

/** Who steered the step that made the frame, drawn onto the frame itself so the two never disagree. */
export function drawSteerer(ctx: CanvasRenderingContext2D, who: Steerer | null | undefined): void {
  if (!who) return;
  const text = who === "person" ? "YOU STEER" : "MODEL STEERS";
  ctx.font = "bold 22px sans-serif";
  const w = ctx.measureText(text).width + 20;
  ctx.fillStyle = who === "person" ? "rgba(200, 60, 20, 0.85)" : "rgba(20, 90, 160, 0.85)";
  ctx.fillRect(10, 10, w, 34);
  ctx.fillStyle = "#fff";
  ctx.fillText(text, 20, 35);
}
