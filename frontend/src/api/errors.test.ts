import { describe, expect, it } from "vitest";
import { errorMessage, readableError } from "./errors";

describe("error texts", () => {
  it("says 'no connection to the server' for the browser's raw network errors", () => {
    for (const raw of ["Failed to fetch", "NetworkError when attempting to fetch resource.", "Load failed"]) {
      expect(readableError(new TypeError(raw))).toBe("no connection to the server");
      expect(errorMessage(new TypeError(raw))).toBe("no connection to the server");
    }
    expect(readableError(new Error("chunk 3: HTTP 503"))).toBe("chunk 3: HTTP 503");
    expect(errorMessage({ error: { code: "x", message: "body.name: too long", details: [] } })).toBe(
      "body.name: too long",
    );
  });
});
