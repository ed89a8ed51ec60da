// A page's keyboard, one way for every page (labeling, driving): the actions by key are read
// at each press (a ref, so they may close over fresh state), win over a focused control (a
// checkbox, a button, a select: Space plays even when "Record corrections" has focus) and are
// listened to in the capture phase, before any element's own handler. None while typing in a
// text field (and, where a page asks with `selectsKeepKeys`, in a focused <select>: the Drive
// page's arrows would steer instead of choosing an option), while `blocked` (a dialog is open)
// or with Ctrl/Meta/Alt held. Space never
// repeats. The arrow keys' steering fallback (lib/labeling/input.ts) always lets go on release
// and on blur, also a key pressed before a text field got focus.

import { useEffect } from "preact/hooks";
import { keyUp, releaseAll } from "../lib/labeling/input";

export interface ShortcutMap {
  /** By KeyboardEvent.key, on key down. */
  down: Record<string, (e: KeyboardEvent) => void>;
  /** By KeyboardEvent.key, on key up (a held key's end, e.g. a takeover button). */
  up?: Record<string, (e: KeyboardEvent) => void>;
  /** The window lost focus: keys held are let go. */
  blur?: () => void;
}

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

export interface ShortcutOptions {
  /** A focused <select> keeps its keys (the arrows and Space choose its option). */
  selectsKeepKeys?: boolean;
}

/** Whether keys typed at `target` are text (a text input, a textarea, an editable element;
 * a select too with `selectsKeepKeys`). */
export function isTyping(target: EventTarget | null, options: ShortcutOptions = {}): boolean {
  const el = target as HTMLElement | null;
  if (!el || !el.tagName) return false;
  if (el.isContentEditable || el.tagName === "TEXTAREA") return true;
  if (el.tagName === "SELECT") return !!options.selectsKeepKeys;
  if (el.tagName !== "INPUT") return false;
  return !NOT_TEXT.has(((el as HTMLInputElement).type || "text").toLowerCase());
}

/** The window's key listeners for `keys` (what useShortcuts adds; apart, to be tested). */
export function shortcutListeners(
  keys: { current: ShortcutMap },
  blocked: boolean,
  options: ShortcutOptions = {},
) {
  const typing = (e: KeyboardEvent) => isTyping(e.target, options);
  const down = (e: KeyboardEvent) => {
    if (typing(e) || blocked || e.ctrlKey || e.metaKey || e.altKey) return;
    const act = keys.current.down[e.key];
    if (!act) return;
    // Not the focused control's own action (a checkbox toggling on Space, a select opening).
    e.preventDefault();
    e.stopPropagation();
    if (e.key === " " && e.repeat) return;
    act(e);
  };
  const up = (e: KeyboardEvent) => {
    // A key held before a text field got focus (or a dialog opened) still lets go.
    const held = keyUp(e.key);
    keys.current.up?.[e.key]?.(e);
    if (typing(e) || blocked) return;
    // Space is a shortcut even on a focused button or checkbox (they activate on keyup).
    if (held || e.key === " ") e.preventDefault();
  };
  const blur = () => {
    releaseAll();
    keys.current.blur?.();
  };
  return { down, up, blur };
}

export function useShortcuts(
  keys: { current: ShortcutMap },
  blocked: boolean,
  { selectsKeepKeys = false }: ShortcutOptions = {},
): void {
  useEffect(() => {
    const { down, up, blur } = shortcutListeners(keys, blocked, { selectsKeepKeys });
    window.addEventListener("keydown", down, true);
    window.addEventListener("keyup", up, true);
    window.addEventListener("blur", blur);
    return () => {
      window.removeEventListener("keydown", down, true);
      window.removeEventListener("keyup", up, true);
      window.removeEventListener("blur", blur);
      blur();
    };
  }, [keys, blocked, selectsKeepKeys]);
}
