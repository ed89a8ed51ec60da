import { describe, expect, it } from "vitest";
import { isTyping } from "./useShortcuts";

// Issue #23 item 7: Space toggled a focused "Record corrections" checkbox instead of playing.
// Shortcuts win over focused controls; only text fields keep their keys.
describe("isTyping", () => {
  const el = (tagName: string, type?: string, isContentEditable = false) =>
    ({ tagName, type, isContentEditable }) as unknown as EventTarget;

  it("leaves the keys to the page's shortcuts on checkboxes, buttons, selects and sliders", () => {
    for (const target of [
      el("INPUT", "checkbox"),
      el("INPUT", "radio"),
      el("INPUT", "range"),
      el("INPUT", "button"),
      el("BUTTON"),
      el("SELECT"),
      el("CANVAS"),
      null,
    ]) {
      expect(isTyping(target)).toBe(false);
    }
  });

  it("leaves the keys to text fields", () => {
    for (const target of [
      el("INPUT", "text"),
      el("INPUT", "number"),
      el("INPUT", "search"),
      el("INPUT", ""),
      el("TEXTAREA"),
      el("DIV", undefined, true),
    ]) {
      expect(isTyping(target)).toBe(true);
    }
  });

  it("counts a select as typing only where the page asks (the Drive page: its arrows steer)", () => {
    expect(isTyping(el("SELECT"))).toBe(false);
    expect(isTyping(el("SELECT"), { selectsKeepKeys: true })).toBe(true);
    expect(isTyping(el("INPUT", "checkbox"), { selectsKeepKeys: true })).toBe(false);
    expect(isTyping(el("BUTTON"), { selectsKeepKeys: true })).toBe(false);
  });
});
