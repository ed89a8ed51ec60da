import { describe, expect, it } from "vitest";
import { afterClose, type Resume, retryDelay } from "./reconnect";

const session = (): Resume => ({ token: "t", resumeS: 60, lostAt: null, tries: 0 });

describe("a dropped drive-along's reconnection", () => {
  it("tries again after a drop, backing off, while the server keeps the session", () => {
    const r = session();
    expect(afterClose(r, 1006, 1000)).toEqual({ retryMs: 250, tries: 1 });
    expect(r.lostAt).toBe(1000);
    expect(afterClose(r, 1006, 2000)).toEqual({ retryMs: 500, tries: 2 });
    expect(afterClose(r, 4409, 3000)).toEqual({ retryMs: 1000, tries: 3 }); // the old connection lingers
    expect(retryDelay(10)).toBe(4000);
    expect(afterClose(r, 1006, 61_001)).toEqual({ retryMs: null, resumeFailed: true }); // too late
  });

  it("stops at a refusal, and never retries a drive that is not a drive-along", () => {
    const r = session();
    expect(afterClose(r, 4403, 0)).toEqual({ retryMs: null, resumeFailed: false });
    r.lostAt = 0;
    expect(afterClose(r, 4404, 10)).toEqual({ retryMs: null, resumeFailed: true }); // its time ran out
    expect(afterClose(null, 1006, 0)).toEqual({ retryMs: null, resumeFailed: false });
    expect(afterClose({ ...session(), resumeS: 0 }, 1006, 0)).toEqual({ retryMs: null, resumeFailed: false });
  });
});
