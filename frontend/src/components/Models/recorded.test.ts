import { describe, expect, it } from "vitest";
import { COLUMNS, isRecorded } from "./recorded";

describe("recorded evaluation columns", () => {
  it("tells recorded kinds from simulators", () => {
    expect(isRecorded("offline")).toBe(true);
    expect(isRecorded("replay")).toBe(true);
    expect(isRecorded("lanefollow")).toBe(false);
  });
  it("ranks by the server's metric first and formats units", () => {
    expect(COLUMNS.offline[0]!.key).toBe("mae_target_deg");
    expect(COLUMNS.replay[0]!.key).toBe("autonomy_pct");
    expect(COLUMNS.offline[0]!.format(1.234)).toBe("1.23°");
    expect(COLUMNS.offline[3]!.format(0.5)).toBe("50.0 %");
    expect(COLUMNS.replay[0]!.format(undefined)).toBe("–");
  });
});
