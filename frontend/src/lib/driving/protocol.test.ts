import { describe, expect, it } from "vitest";
import { asksForWheel, changed, DriveStats, driveUrl, parseFrame } from "./protocol";

function frame(header: object, jpeg: number[]): ArrayBuffer {
  const head = new TextEncoder().encode(JSON.stringify(header));
  const out = new Uint8Array(4 + head.length + jpeg.length);
  new DataView(out.buffer).setUint32(0, head.length, false);
  out.set(head, 4);
  out.set(jpeg, 4 + head.length);
  return out.buffer;
}

describe("parseFrame", () => {
  it("splits the header from the JPEG", () => {
    const { header, jpeg } = parseFrame(
      frame({ k: 7, t: 0.35, theta: -0.2, lateral: 0.1, wheels_off: 0, ack: 3 }, [0xff, 0xd8, 1]),
    );
    expect(header.k).toBe(7);
    expect(header.ack).toBe(3);
    expect(Array.from(jpeg)).toEqual([0xff, 0xd8, 1]);
  });
});

describe("driveUrl", () => {
  it("follows the page's scheme", () => {
    expect(driveUrl({ protocol: "https:", host: "h:1" }, 4, "easy", 9)).toBe(
      "wss://h:1/api/projects/4/sim-drive?track=easy&seed=9",
    );
    expect(driveUrl({ protocol: "http:", host: "h" }, 4, "hard", 0)).toBe(
      "ws://h/api/projects/4/sim-drive?track=hard&seed=0",
    );
  });

  it("names the model of a drive-along", () => {
    expect(driveUrl({ protocol: "http:", host: "h" }, 4, "easy", 1, 12)).toBe(
      "ws://h/api/projects/4/sim-drive?track=easy&seed=1&model_id=12",
    );
  });

  it("names the drive-along task it drives for", () => {
    expect(driveUrl({ protocol: "http:", host: "h" }, 4, "easy", 1, 12, 7)).toBe(
      "ws://h/api/projects/4/sim-drive?track=easy&seed=1&model_id=12&task=7",
    );
  });
});

describe("takeover timing", () => {
  it("asks for the wheel past the threshold or with the button, as the server decides", () => {
    expect(asksForWheel(0.3, false, 0.3)).toBe(false);
    expect(asksForWheel(-0.31, false, 0.3)).toBe(true);
    expect(asksForWheel(0, true, 0.3)).toBe(true);
  });

  it("times a takeover to the first frame the server says the person steered", () => {
    const s = new DriveStats(50);
    s.takeoverSent(4, 1000);
    s.takeoverSent(5, 1010); // still asking: the first input is the one timed
    s.shown({ ack: 3, who: "model" }, 1020, true);
    s.shown({ ack: 5, who: "model" }, 1040, true); // never counted as the person's
    expect(s.takeoverLatencies).toEqual([]);
    s.shown({ ack: 5, who: "person" }, 1090, true);
    expect(s.takeoverLatencies).toEqual([90]);
    expect(s.percentile(95, s.takeoverLatencies)).toBe(90);
    s.takeoverSent(9, 2000);
    s.takeoverWithdrawn(); // let go before any frame answered: nothing to time
    s.shown({ ack: 9, who: "person" }, 2050, true);
    expect(s.takeoverLatencies).toEqual([90]);
  });
});

describe("DriveStats", () => {
  it("times each input to the first frame that answers it", () => {
    const s = new DriveStats(50);
    s.sent(1, 1000);
    s.shown({ ack: 0 }, 1030, true); // made before the input arrived
    s.shown({ ack: 1 }, 1070, true);
    s.shown({ ack: 1 }, 1120, true); // answers nothing new
    expect(s.latencies).toEqual([70]);
  });

  it("counts only the newest of inputs overtaken before a step", () => {
    const s = new DriveStats(50);
    s.sent(1, 0);
    s.sent(2, 10);
    s.shown({ ack: 2 }, 40, true);
    expect(s.latencies).toEqual([30]);
    expect(s.percentile(95)).toBe(30);
  });

  it("counts frames shown late while running, not across a pause", () => {
    const s = new DriveStats(50);
    s.shown({ ack: 0 }, 0, true);
    s.shown({ ack: 0 }, 50, true);
    s.shown({ ack: 0 }, 200, true); // late
    s.sent(1, 4000);
    s.stopped();
    s.shown({ ack: 1 }, 5000, true);
    expect(s.lateFrames).toBe(1);
    expect(s.latencies).toEqual([]); // waited out a pause: not latency
    expect(s.framesShown).toBe(4);
  });
});

describe("changed", () => {
  it("ignores axis noise but never a return to centre", () => {
    expect(changed(0.5, null)).toBe(true);
    expect(changed(0.5005, 0.5)).toBe(false);
    expect(changed(0.51, 0.5)).toBe(true);
    expect(changed(0, 0.001)).toBe(true);
    expect(changed(0, 0)).toBe(false);
  });
});
