// The labeling page's keyboard: playback keys on the engine, the arrow keys as a steering
// fallback while playing (lib/labeling/input.ts), and the page's own shortcuts (`extra`,
// read when a key is pressed). They win over a focused control (a checkbox, a button, the
// speed select: Space plays even when "Record corrections" has focus) and are listened to in
// the capture phase, before any element's own handler. None while typing in a text field or
// while a dialog is open.

import { useEffect } from "preact/hooks";
import type { LabelingEngine } from "../../lib/labeling/engine";
import { keyDown, keyUp, releaseAll } from "../../lib/labeling/input";

/** Input types that are not text fields: their keys belong to the page's shortcuts. */
const NOT_TEXT = new Set([
  "button",
  "checkbox",
  "color",
  "file",
  "image",
  "radio",
  "range",
  "reset",
  "submit",
]);

/** Whether keys typed at `target` are text (a text input, a textarea, an editable element). */
export function isTyping(target: EventTarget | null): boolean {
  const el = target as HTMLElement | null;
  if (!el || !el.tagName) return false;
  if (el.isContentEditable || el.tagName === "TEXTAREA") return true;
  if (el.tagName !== "INPUT") return false;
  return !NOT_TEXT.has(((el as HTMLInputElement).type || "text").toLowerCase());
}

export function useShortcuts(
  engine: { current: LabelingEngine | null },
  extra: { current: Record<string, () => void> },
  blocked: boolean,
): void {
  // Keyboard: shortcuts and the arrow-key fallback.
  useEffect(() => {
    const down = (e: KeyboardEvent) => {
      if (isTyping(e.target) || blocked || e.ctrlKey || e.metaKey || e.altKey) return;
      if (e.key === "?") {
        e.preventDefault();
        extra.current.help?.();
        return;
      }
      const eng = engine.current;
      if (!eng) return;
      if (e.key === "ArrowLeft" || e.key === "ArrowRight") {
        e.preventDefault();
        if (eng.playing) keyDown(e.key);
        else eng.step(e.key === "ArrowLeft" ? -1 : 1);
        return;
      }
      const actions: Record<string, () => void> = {
        " ": () => eng.togglePlay(),
        ",": () => eng.step(-1),
        ".": () => eng.step(1),
        "[": () => eng.speedStep(-1),
        "]": () => eng.speedStep(1),
        Home: () => eng.seek(0),
        End: () => eng.seek(eng.clock.length - 1),
        ...extra.current,
      };
      const act = actions[e.key];
      if (act) {
        // Not the focused control's own action (a checkbox toggling on Space, a select opening).
        e.preventDefault();
        e.stopPropagation();
        if (e.key === " " && e.repeat) return;
        act();
      }
    };
    const up = (e: KeyboardEvent) => {
      if (isTyping(e.target) || blocked) {
        keyUp(e.key); // a key held before the field got focus still lets go
        return;
      }
      if (keyUp(e.key)) e.preventDefault();
      // Space is play/pause even on a focused button or checkbox (they activate on keyup).
      else if (e.key === " ") e.preventDefault();
    };
    const blur = () => releaseAll();
    window.addEventListener("keydown", down, true);
    window.addEventListener("keyup", up, true);
    window.addEventListener("blur", blur);
    return () => {
      window.removeEventListener("keydown", down, true);
      window.removeEventListener("keyup", up, true);
      window.removeEventListener("blur", blur);
      releaseAll();
    };
  }, [engine, blocked]);
}
