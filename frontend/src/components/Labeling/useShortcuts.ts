// The labeling page's keys on the shared shortcut hook (src/hooks/useShortcuts.ts): playback
// keys on the engine, the arrow keys as a steering fallback while playing (step a frame while
// paused), and the page's own shortcuts (`extra`, read when a key is pressed).

import { useRef } from "preact/hooks";
import { type ShortcutMap, useShortcuts } from "../../hooks/useShortcuts";
import type { LabelingEngine } from "../../lib/labeling/engine";
import { keyDown } from "../../lib/labeling/input";

export function usePlaybackKeys(
  engine: { current: LabelingEngine | null },
  extra: Record<string, () => void>,
  blocked: boolean,
): void {
  const keys = useRef<ShortcutMap>({ down: {} });
  const on = (act: (eng: LabelingEngine) => void) => () => {
    const eng = engine.current;
    if (eng) act(eng);
  };
  const arrow = (key: "ArrowLeft" | "ArrowRight") =>
    on((eng) => {
      if (eng.playing) keyDown(key);
      else eng.step(key === "ArrowLeft" ? -1 : 1);
    });
  keys.current = {
    down: {
      ArrowLeft: arrow("ArrowLeft"),
      ArrowRight: arrow("ArrowRight"),
      " ": on((eng) => eng.togglePlay()),
      ",": on((eng) => eng.step(-1)),
      ".": on((eng) => eng.step(1)),
      "[": on((eng) => eng.speedStep(-1)),
      "]": on((eng) => eng.speedStep(1)),
      Home: on((eng) => eng.seek(0)),
      End: on((eng) => eng.seek(eng.clock.length - 1)),
      ...extra,
    },
  };
  useShortcuts(keys, blocked);
}
