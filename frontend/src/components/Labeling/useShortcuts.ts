// The labeling page's keyboard: playback keys on the engine, the arrow keys as a steering
// fallback while playing (lib/labeling/input.ts), and the page's own shortcuts (`extra`,
// read when a key is pressed). None while typing in a field or while a dialog is open.

import { useEffect } from "preact/hooks";
import type { LabelingEngine } from "../../lib/labeling/engine";
import { keyDown, keyUp, releaseAll } from "../../lib/labeling/input";

function isTyping(target: EventTarget | null): boolean {
  const el = target as HTMLElement | null;
  if (!el || !el.tagName) return false;
  return el.isContentEditable || ["INPUT", "SELECT", "TEXTAREA"].includes(el.tagName);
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
        e.preventDefault();
        if (e.key === " " && e.repeat) return;
        act();
      }
    };
    const up = (e: KeyboardEvent) => {
      if (keyUp(e.key)) e.preventDefault();
      // Space is play/pause even on a focused button (a button activates on keyup).
      else if (e.key === " " && !isTyping(e.target)) e.preventDefault();
    };
    const blur = () => releaseAll();
    window.addEventListener("keydown", down);
    window.addEventListener("keyup", up);
    window.addEventListener("blur", blur);
    return () => {
      window.removeEventListener("keydown", down);
      window.removeEventListener("keyup", up);
      window.removeEventListener("blur", blur);
      releaseAll();
    };
  }, [engine, blocked]);
}
