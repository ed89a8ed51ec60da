import { describe, expect, it } from "vitest";
import type { SenderStatus } from "../../lib/labeling/sender";
import { saveText } from "./SaveIndicator";

const base: SenderStatus = { buffered: 0, state: "saving", reason: null, retryAt: null, failures: 0 };

describe("saveText", () => {
  it("says all is saved only once the sender found the buffer empty", () => {
    expect(saveText(base, 0).text).toBe("Saving…");
    expect(saveText({ ...base, buffered: 12 }, 0).text).toBe("Saving 12 samples…");
    expect(saveText({ ...base, buffered: 1 }, 0).text).toBe("Saving 1 sample…");
    expect(saveText({ ...base, state: "saved" }, 0)).toMatchObject({
      text: "All corrections saved",
      ok: true,
    });
  });

  it("says how many samples wait and when the next try is while unsaved", () => {
    const s: SenderStatus = {
      ...base,
      state: "unsaved",
      buffered: 40,
      reason: "HTTP 503",
      retryAt: 5_500,
      failures: 2,
    };
    expect(saveText(s, 1_000)).toMatchObject({
      text: "Unsaved: 40 samples buffered, retrying in 5 s (HTTP 503)",
      bad: true,
    });
  });
});
