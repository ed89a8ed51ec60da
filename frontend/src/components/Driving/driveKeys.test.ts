import { afterEach, describe, expect, it, vi } from "vitest";
import { shortcutListeners } from "../../hooks/useShortcuts";
import type { DriveState } from "../../lib/driving/protocol";
import { pollInput, releaseAll } from "../../lib/labeling/input";
import { DRIVE_SHORTCUTS, driveKeys } from "./useDriveInput";

// The Drive page's keyboard on the shared shortcut hook, as useDriveInput sets it up: Space
// starts, pauses and resumes, the arrows steer, Shift is the takeover button; a focused select
// (the save form's Kind) keeps its keys, so choosing a kind never steers or pauses the car.
describe("the Drive page's keys", () => {
  const el = (tagName: string, type?: string) =>
    ({ tagName, type, isContentEditable: false }) as unknown as EventTarget;
  const press = (key: string, target: EventTarget | null = el("BODY"), repeat = false) =>
    ({
      key,
      target,
      repeat,
      ctrlKey: false,
      metaKey: false,
      altKey: false,
      preventDefault: vi.fn(),
      stopPropagation: vi.fn(),
    }) as unknown as KeyboardEvent & { preventDefault: ReturnType<typeof vi.fn> };

  const page = (state: DriveState, blocked = false) => {
    const sent: object[] = [];
    const stateRef = { current: state };
    const shiftHeld = { current: false };
    const keys = { current: driveKeys(stateRef, shiftHeld, (m) => sent.push(m)) };
    return { sent, shiftHeld, ...shortcutListeners(keys, blocked, DRIVE_SHORTCUTS) };
  };

  afterEach(() => releaseAll());

  it("starts, pauses and resumes on Space, once per press, and keeps Space from the page", () => {
    for (const [state, type] of [
      ["ready", "start"],
      ["countdown", "pause"],
      ["running", "pause"],
      ["paused", "resume"],
    ] as const) {
      const p = page(state);
      const e = press(" ", el("BUTTON"));
      p.down(e);
      p.down(press(" ", el("BUTTON"), true));
      expect(p.sent).toEqual([{ type }]);
      expect(e.preventDefault).toHaveBeenCalled();
      const up = press(" ", el("BUTTON"));
      p.up(up);
      expect(up.preventDefault).toHaveBeenCalled(); // a focused button does not click as well
    }
  });

  it("steers with the arrows and holds the takeover button with Shift until release or blur", () => {
    const p = page("running");
    p.down(press("ArrowLeft"));
    expect(pollInput(performance.now()).source).toBe("keyboard");
    p.up(press("ArrowLeft"));
    expect(pollInput(performance.now()).value).toBe(0);
    p.down(press("Shift"));
    expect(p.shiftHeld.current).toBe(true);
    p.up(press("Shift"));
    expect(p.shiftHeld.current).toBe(false);
    p.down(press("Shift"));
    p.blur();
    expect(p.shiftHeld.current).toBe(false);
  });

  it("leaves Space and the arrows to a focused select and to the Name field", () => {
    for (const target of [el("SELECT"), el("INPUT", "text")]) {
      const p = page("running");
      const keys = [" ", "ArrowLeft", "ArrowRight", "Shift"].map((k) => press(k, target));
      for (const e of keys) p.down(e);
      expect(p.sent).toEqual([]);
      expect(p.shiftHeld.current).toBe(false);
      expect(pollInput(performance.now()).value).toBe(0);
      for (const e of keys) expect(e.preventDefault).not.toHaveBeenCalled();
      const up = press(" ", target);
      p.up(up);
      expect(up.preventDefault).not.toHaveBeenCalled(); // the select opens as usual
    }
  });

  it("does nothing while the input settings dialog is open", () => {
    const p = page("running", true);
    p.down(press(" "));
    p.down(press("Shift"));
    expect(p.sent).toEqual([]);
    expect(p.shiftHeld.current).toBe(false);
  });
});
