import { useSyncExternalStore } from "preact/compat";
import type { LabelingEngine } from "../../lib/labeling/engine";
import { type EngineSnapshot, INITIAL_SNAPSHOT } from "../../lib/labeling/snapshot";

const noSubscribe = () => () => {};
const initial = () => INITIAL_SNAPSHOT;

/**
 * The engine's view and stats for rendering (lib/labeling/snapshot.ts): the component
 * re-renders when the engine publishes a new snapshot, never on a timer.
 */
export function useEngineSnapshot(engine: LabelingEngine | null): EngineSnapshot {
  return useSyncExternalStore(engine ? engine.subscribe : noSubscribe, engine ? engine.getSnapshot : initial);
}
