import { useEffect, useState } from "preact/hooks";
import { type InputState, inputState } from "../../lib/labeling/input";

/** A copy of the live input state, refreshed `hz` times a second, for display only. */
export function useInputSnapshot(hz = 15, enabled = true): InputState {
  const [snap, setSnap] = useState<InputState>(() => ({ ...inputState }));
  useEffect(() => {
    if (!enabled) return;
    const id = setInterval(() => setSnap({ ...inputState, rawAxes: [...inputState.rawAxes] }), 1000 / hz);
    return () => clearInterval(id);
  }, [hz, enabled]);
  return snap;
}
