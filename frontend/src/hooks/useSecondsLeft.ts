import { useEffect, useState } from "preact/hooks";

/**
 * Whole seconds until `deadline` (ms on the `now` clock), or null without one. The component
 * calling it re-renders each time the number drops, and only while it counts down: a retry
 * countdown costs one small re-render a second, not a page-wide timer.
 */
export function useSecondsLeft(deadline: number | null, now: () => number): number | null {
  const [, setTick] = useState(0);
  const left = deadline === null ? null : Math.max(0, Math.ceil((deadline - now()) / 1000));
  useEffect(() => {
    if (deadline === null || left === null || left <= 0) return;
    const untilNext = deadline - now() - (left - 1) * 1000; // when the shown number drops
    const id = setTimeout(() => setTick((t) => t + 1), Math.max(0, untilNext) + 1);
    return () => clearTimeout(id);
  }, [deadline, left, now]);
  return left;
}
