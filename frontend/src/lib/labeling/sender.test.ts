import "fake-indexeddb/auto";
import { IDBFactory } from "fake-indexeddb";
import { describe, expect, it } from "vitest";
import { backoffDelay } from "./backoff";
import type { Sample } from "./sampler";
import { type PostResult, SampleSender, type SenderStatus, type Timers } from "./sender";
import { type Batch, IdbSampleStore, type SampleStore } from "./store";

const scope = { driveId: 3, passId: 7 };

function samples(from: number, to: number, c = 0.1): Sample[] {
  return Array.from({ length: to - from + 1 }, (_, i) => ({ frame: from + i, c, t: 1000 + from + i }));
}

/** Timers under the test's control: run() fires everything due. */
function fakeTimers(
  settle = async () => {
    for (let i = 0; i < 20; i++) await new Promise((r) => setTimeout(r, 0));
  },
) {
  let now = 0;
  let next = 1;
  const due = new Map<number, { at: number; fn: () => void }>();
  const timers: Timers = {
    now: () => now,
    setTimeout: (fn, ms) => {
      const id = next++;
      due.set(id, { at: now + ms, fn });
      return id;
    },
    clearTimeout: (h) => void due.delete(h as number),
  };
  async function advance(ms: number) {
    const end = now + ms;
    for (;;) {
      let first = [...due.entries()].sort((a, b) => a[1].at - b[1].at)[0];
      // Nothing due: work still settling may yet set a timer.
      for (let i = 0; i < 5 && !first; i++) {
        await settle();
        first = [...due.entries()].sort((a, b) => a[1].at - b[1].at)[0];
      }
      if (!first || first[1].at > end) break;
      due.delete(first[0]);
      now = first[1].at;
      first[1].fn();
      // let the async flush settle (IndexedDB callbacks are macrotasks in fake-indexeddb)
      await settle();
    }
    now = end;
  }
  return { timers, advance, pending: () => due.size };
}

async function newStore() {
  return IdbSampleStore.open(1, new IDBFactory());
}

describe("backoffDelay", () => {
  it("doubles from the base up to the cap, with jitter below the nominal delay", () => {
    const opts = { baseMs: 1000, maxMs: 8000, jitter: 0 };
    expect([1, 2, 3, 4, 5, 9].map((n) => backoffDelay(n, opts))).toEqual([
      1000, 2000, 4000, 8000, 8000, 8000,
    ]);
    const jittered = { ...opts, jitter: 0.5 };
    expect(backoffDelay(3, jittered, () => 0)).toBe(4000);
    expect(backoffDelay(3, jittered, () => 1)).toBe(2000);
  });
});

describe("IdbSampleStore", () => {
  it("keeps one pending sample per frame, the newest", async () => {
    const store = await newStore();
    await store.add(scope, samples(0, 4, 0.1));
    await store.add(scope, samples(2, 3, 0.9));
    expect(await store.count()).toBe(5);
    const batch = await store.cutBatch(100, () => "b1");
    expect(batch?.samples.map((s) => s.c)).toEqual([0.1, 0.1, 0.9, 0.9, 0.1]);
    expect(batch?.seq).toBe(0);
  });

  it("cuts batches of one scope with increasing seq, kept until acknowledged", async () => {
    const store = await newStore();
    await store.add(scope, samples(0, 9));
    await store.add({ driveId: 4, passId: 8 }, [{ frame: 0, c: 0, t: 99999 }]);
    const a = await store.cutBatch(6, () => "a");
    const b = await store.cutBatch(6, () => "b");
    expect(a?.samples.map((s) => s.frame)).toEqual([0, 1, 2, 3, 4, 5]);
    expect(b?.samples.map((s) => s.frame)).toEqual([6, 7, 8, 9]);
    expect([a?.seq, b?.seq]).toEqual([0, 1]);
    expect((await store.batches()).map((x) => x.clientBatchId)).toEqual(["a", "b"]);
    expect(await store.count()).toBe(11);
    await store.ack("a");
    expect(await store.count()).toBe(5);
    const c = await store.cutBatch(6, () => "c");
    expect(c).toMatchObject({ driveId: 4, passId: 8, seq: 0 });
  });

  // Issue #23 item 10: the server rebuilds "Undo last take" from the take each batch names.
  it("never mixes takes in a batch, and the batch names its take", async () => {
    const store = await newStore();
    const tagged = (from: number, to: number, take: number) => samples(from, to).map((x) => ({ ...x, take }));
    await store.add(scope, tagged(0, 4, 111));
    await store.add(scope, tagged(5, 7, 222));
    const a = await store.cutBatch(100, () => "a");
    const b = await store.cutBatch(100, () => "b");
    expect([a?.take, a?.samples.map((x) => x.frame)]).toEqual([111, [0, 1, 2, 3, 4]]);
    expect([b?.take, b?.samples.map((x) => x.frame)]).toEqual([222, [5, 6, 7]]);
    await store.add(scope, samples(8, 8)); // a sample of no known take
    expect((await store.cutBatch(100, () => "c"))?.take).toBeNull();
  });

  it("survives closing and reopening (a reload)", async () => {
    const factory = new IDBFactory();
    const first = await IdbSampleStore.open(1, factory);
    await first.add(scope, samples(0, 2));
    await first.cutBatch(2, () => "kept");
    first.close();
    const second = await IdbSampleStore.open(1, factory);
    expect((await second.batches()).map((b) => b.clientBatchId)).toEqual(["kept"]);
    expect(await second.count()).toBe(3);
    expect(await second.nextSeq(scope)).toBe(1);
  });
});

describe("SampleSender", () => {
  function recordingPost(results: ("ok" | "retry" | "rejected")[]) {
    const sent: Batch[] = [];
    const post = async (batch: Batch): Promise<PostResult> => {
      sent.push(structuredClone(batch));
      const kind = results.shift() ?? "ok";
      if (kind === "ok") return { kind };
      return { kind, reason: kind === "retry" ? "HTTP 503" : "frame 99 out of range" };
    };
    return { sent, post };
  }

  it("sends what is buffered every interval, then reports saved", async () => {
    const store = await newStore();
    const { timers, advance } = fakeTimers();
    const { sent, post } = recordingPost([]);
    const statuses: SenderStatus[] = [];
    const sender = new SampleSender({
      store,
      post,
      timers,
      onStatus: (s) => statuses.push(s),
      newId: () => `id${sent.length}`,
    });
    sender.start();
    await store.add(scope, samples(0, 29));
    await advance(1000);
    expect(sent).toHaveLength(1);
    expect(sent[0]?.samples).toHaveLength(30);
    await store.add(scope, samples(30, 59));
    sender.added(30);
    expect(sender.current).toMatchObject({ state: "saving", buffered: 30 });
    await advance(1000);
    expect(sent).toHaveLength(2);
    expect(sent[1]?.seq).toBe(1);
    expect(statuses.at(-1)).toMatchObject({ state: "saved", buffered: 0 });
    sender.stop();
  });

  // The save badge renders from subscribe/getSnapshot: told of each change, and only then.
  it("tells its subscribers when the status changed, and not otherwise", async () => {
    const store = await newStore();
    const { timers, advance } = fakeTimers();
    const { post } = recordingPost([]);
    const sender = new SampleSender({ store, post, timers, newId: () => "b" });
    const seen: SenderStatus[] = [];
    const unsubscribe = sender.subscribe(() => seen.push(sender.getSnapshot()));
    sender.start();
    await advance(1000);
    expect(seen.at(-1)).toMatchObject({ state: "saved", buffered: 0 });
    const quiet = seen.length;
    await advance(3000); // nothing buffered: each tick finds the same status
    expect(seen).toHaveLength(quiet);
    await store.add(scope, samples(0, 9));
    sender.added(10);
    expect(seen.at(-1)).toMatchObject({ buffered: 10 });
    await advance(1000);
    expect(seen.at(-1)).toMatchObject({ state: "saved", buffered: 0 });
    unsubscribe();
    sender.added(5);
    expect(seen.at(-1)).toMatchObject({ buffered: 0 });
    sender.stop();
  });

  it("keeps the batch on failure and retries the same batch id with backoff", async () => {
    const store = await newStore();
    const { timers, advance } = fakeTimers();
    const { sent, post } = recordingPost(["retry", "retry", "ok"]);
    let id = 0;
    const sender = new SampleSender({
      store,
      post,
      timers,
      backoff: { baseMs: 1000, maxMs: 30_000, jitter: 0 },
      newId: () => `b${++id}`,
    });
    await store.add(scope, samples(0, 9));
    sender.start();
    await advance(0);
    expect(sent).toHaveLength(1);
    expect(sender.current).toMatchObject({ state: "unsaved", buffered: 10, failures: 1, reason: "HTTP 503" });
    await advance(999);
    expect(sent).toHaveLength(1); // waits out the backoff
    await advance(1);
    expect(sent).toHaveLength(2);
    expect(sender.current.failures).toBe(2);
    await advance(1999);
    expect(sent).toHaveLength(2);
    await advance(1);
    expect(sent.map((b) => b.clientBatchId)).toEqual(["b1", "b1", "b1"]);
    expect(sender.current).toMatchObject({ state: "saved", buffered: 0 });
    sender.stop();
  });

  it("resends a buffer left by an earlier page before cutting new batches", async () => {
    const factory = new IDBFactory();
    const before = await IdbSampleStore.open(1, factory);
    await before.add(scope, samples(0, 4));
    await before.cutBatch(3, () => "left-over");
    before.close();
    const store = await IdbSampleStore.open(1, factory);
    const { timers, advance } = fakeTimers();
    const { sent, post } = recordingPost([]);
    const sender = new SampleSender({ store, post, timers, newId: () => "new" });
    sender.start();
    await advance(0);
    expect(sent.map((b) => [b.clientBatchId, b.seq, b.samples.map((s) => s.frame)])).toEqual([
      ["left-over", 0, [0, 1, 2]],
      ["new", 1, [3, 4]],
    ]);
    sender.stop();
  });

  it("renumbers a batch whose seq another tab took, keeping its id", async () => {
    const store = await newStore();
    const { timers, advance } = fakeTimers();
    const sent: [string, number][] = [];
    const sender = new SampleSender({
      store,
      timers,
      newId: () => "mine",
      post: async (b) => {
        sent.push([b.clientBatchId, b.seq]);
        return b.seq === 0 ? { kind: "renumber", seq: 5 } : { kind: "ok" };
      },
    });
    await store.add(scope, samples(0, 1));
    sender.start();
    await advance(0);
    expect(sent).toEqual([
      ["mine", 0],
      ["mine", 5],
    ]);
    expect(await store.nextSeq(scope)).toBe(6);
    sender.stop();
  });

  it("stops on a rejected batch and keeps it", async () => {
    const store = await newStore();
    const { timers, advance, pending } = fakeTimers();
    const { sent, post } = recordingPost(["rejected"]);
    const sender = new SampleSender({ store, post, timers });
    await store.add(scope, samples(0, 1));
    sender.start();
    await advance(0);
    expect(sender.current).toMatchObject({ state: "rejected", reason: "frame 99 out of range", buffered: 2 });
    expect(pending()).toBe(0);
    await advance(10_000);
    expect(sent).toHaveLength(1);
  });

  it("treats a thrown error (offline) as retryable and nudge() skips the wait", async () => {
    const store = await newStore();
    const { timers, advance } = fakeTimers();
    let offline = true;
    let calls = 0;
    const sender = new SampleSender({
      store,
      timers,
      post: async () => {
        calls++;
        if (offline) throw new TypeError("Failed to fetch");
        return { kind: "ok" };
      },
    });
    await store.add(scope, samples(0, 1));
    sender.start();
    await advance(0);
    expect(sender.current).toMatchObject({ state: "unsaved", reason: "no connection to the server" });
    offline = false;
    sender.nudge();
    await advance(0);
    expect(calls).toBe(2);
    expect(sender.current.state).toBe("saved");
    sender.stop();
  });
  // Found by tests/e2e/test_faults.py (requests that hang while the network is gone): with no
  // timeout the flush waited on the lost POST forever, "Saving…" and nothing sent after it.
  it("gives up on a POST with no answer, shows Unsaved and resends the same batch id", async () => {
    const store = await newStore();
    const { timers, advance } = fakeTimers();
    const sent: string[] = [];
    const aborted: boolean[] = [];
    let hang = true;
    const sender = new SampleSender({
      store,
      timers,
      timeoutMs: 10_000,
      backoff: { baseMs: 1000, maxMs: 30_000, jitter: 0 },
      newId: () => `b${sent.length}`,
      post: (batch, signal) => {
        sent.push(batch.clientBatchId);
        if (!hang) return Promise.resolve({ kind: "ok" });
        signal.addEventListener("abort", () => aborted.push(true));
        return new Promise<PostResult>(() => {}); // never answered
      },
    });
    await store.add(scope, samples(0, 9));
    sender.added(10);
    sender.start();
    await advance(0);
    expect(sent).toEqual(["b0"]);
    expect(sender.current.state).toBe("saving");
    await advance(10_000);
    expect(aborted).toEqual([true]);
    expect(sender.current).toMatchObject({
      state: "unsaved",
      buffered: 10,
      failures: 1,
      reason: "no answer in 10 s",
    });
    hang = false;
    await advance(1000); // the backoff
    expect(sent).toEqual(["b0", "b0"]);
    expect(sender.current).toMatchObject({ state: "saved", buffered: 0 });
    sender.stop();
  });

  // Found by tests/e2e/test_faults.py (a session revoked mid-labeling): after the new login the
  // page said "All corrections saved" while the last session's batch was still on its way.
  it("counts what a previous page left in the buffer before the first answer comes", async () => {
    const store = await newStore();
    await store.add(scope, samples(0, 24));
    await store.cutBatch(10, () => "left-by-the-last-page");
    const { timers, advance } = fakeTimers();
    let answer: (r: PostResult) => void = () => {};
    const sender = new SampleSender({
      store,
      timers,
      newId: () => "next",
      post: () => new Promise<PostResult>((resolve) => (answer = resolve)),
    });
    expect(sender.current.state).not.toBe("saved");
    sender.start();
    await advance(0);
    expect(sender.current).toMatchObject({ state: "saving", buffered: 25 });
    const settle = async () => {
      for (let i = 0; i < 20; i++) await new Promise((r) => setTimeout(r, 0));
    };
    answer({ kind: "ok" });
    await settle();
    expect(sender.current).toMatchObject({ state: "saving", buffered: 15 });
    answer({ kind: "ok" });
    await settle();
    expect(sender.current).toMatchObject({ state: "saved", buffered: 0 });
    sender.stop();
  });
});

describe("SampleSender's count of the buffer", () => {
  // Found by tests/e2e/test_team_workflow.py on a loaded machine: the samples of a pause came
  // while the last flush was reading the buffer's count, the stale count (0) won, and the page
  // said "All corrections saved" with the last frames still waiting for the next send.
  it("never says saved with samples added while it counted the buffer", async () => {
    const store = await newStore();
    let release: (() => void) | null = null;
    let gate = true; // the count after the flush's last batch is answered late
    const count = store.count.bind(store);
    store.count = async () => {
      const n = await count(); // read now, answered later: as a slow IndexedDB does
      if (gate && posted.length > 0) await new Promise<void>((r) => (release = r));
      return n;
    };
    const posted: number[][] = [];
    const sender = new SampleSender({
      store,
      timers: fakeTimers().timers,
      post: async (b) => {
        posted.push(b.samples.map((s) => s.frame));
        return { kind: "ok" };
      },
    });
    await store.add(scope, samples(0, 4));
    sender.added(5);
    const flush = sender.flush();
    for (let i = 0; i < 50 && release === null; i++) await new Promise((r) => setTimeout(r, 0));
    expect(release).not.toBeNull();
    sender.added(1); // the pause's last sample, while the count is out
    await store.add(scope, samples(5, 5));
    gate = false;
    release!();
    await flush;
    expect(posted).toEqual([[0, 1, 2, 3, 4]]);
    expect(sender.current.state).not.toBe("saved");
    expect(sender.current.buffered).toBeGreaterThan(0);
    await sender.flush();
    expect(posted).toEqual([[0, 1, 2, 3, 4], [5]]);
    expect(sender.current).toMatchObject({ state: "saved", buffered: 0 });
  });
});

// Issue #23 item 8: while playing on a loaded machine the badge climbed to 500-900 unsent
// samples, sends 3-18 s apart although each POST took 56-252 ms. The page wrote each animation
// frame's samples in a transaction of its own; when a transaction costs more than an animation
// frame lasts, IndexedDB's queue of them grows without end and the sender's cut and ack wait
// behind it. This buffer commits one transaction at a time, each costing `txMs` of the fake
// clock, in order (as IndexedDB runs transactions on the same store).
describe("SampleSender while playing on a slow machine", () => {
  // node's setImmediate (vitest runs in node; the app's types have no node globals)
  const immediate = (globalThis as unknown as { setImmediate: (fn: (v?: unknown) => void) => void })
    .setImmediate;
  function slowStore(inner: IdbSampleStore, clock: ReturnType<typeof fakeTimers>, txMs: number) {
    let queue: Promise<unknown> = Promise.resolve();
    const serial =
      <A extends unknown[], R>(fn: (...a: A) => Promise<R>) =>
      (...a: A): Promise<R> => {
        const run = queue.then(() =>
          new Promise<void>((r) => clock.timers.setTimeout(r, txMs)).then(() => fn(...a)),
        );
        queue = run.catch(() => {});
        return run;
      };
    const store: SampleStore = {
      add: serial(inner.add.bind(inner)),
      cutBatch: serial(inner.cutBatch.bind(inner)),
      batches: serial(inner.batches.bind(inner)),
      ack: serial(inner.ack.bind(inner)),
      count: serial(inner.count.bind(inner)),
      nextSeq: serial(inner.nextSeq.bind(inner)),
      raiseSeq: serial(inner.raiseSeq.bind(inner)),
      renumber: serial(inner.renumber.bind(inner)),
    };
    return store;
  }

  /**
   * 20 s of playback: animation frames at 12.5 Hz (a slow display), two drive frames each
   * (20 fps at 1.25×), every transaction 100 ms, every POST 250 ms. Returns how long each
   * sample waited from being handed over to being acknowledged, and when POSTs started.
   */
  async function play(hand: (sender: SampleSender, store: SampleStore, xs: Sample[]) => void) {
    // Settling with setImmediate (fake-indexeddb's own macrotasks) keeps 20 s of fake time fast.
    const clock = fakeTimers(async () => {
      for (let i = 0; i < 8; i++) await new Promise((r) => immediate(r));
    });
    const store = slowStore(await newStore(), clock, 100);
    const handed = new Map<number, number>();
    const acked = new Map<number, number>();
    const posts: number[] = [];
    const sender = new SampleSender({
      store,
      timers: clock.timers,
      post: (b) => {
        posts.push(clock.timers.now());
        return new Promise((resolve) =>
          clock.timers.setTimeout(() => {
            for (const x of b.samples) acked.set(x.frame, clock.timers.now());
            resolve({ kind: "ok" });
          }, 250),
        );
      },
    });
    sender.start();
    let frame = 0;
    const animationFrame = () => {
      if (clock.timers.now() >= 20_000) return;
      const xs = [frame, frame + 1].map((f) => ({ frame: f, c: 0.1, t: clock.timers.now() }));
      for (const x of xs) handed.set(x.frame, clock.timers.now());
      frame += 2;
      hand(sender, store, xs);
      clock.timers.setTimeout(animationFrame, 80);
    };
    animationFrame();
    await clock.advance(40_000); // playback, then time to send the rest
    sender.stop();
    const waits = [...handed].map(([f, at]) => (acked.get(f) ?? Number.POSITIVE_INFINITY) - at);
    const gaps = posts.slice(1).map((t, i) => t - (posts[i] as number));
    return { waits, gaps, status: sender.current, frames: frame };
  }

  it("sends at least every second and leaves at most ~2 s of labels unsent", async () => {
    const { waits, gaps, status, frames } = await play((sender, _store, xs) => sender.add(scope, xs));
    expect(waits).toHaveLength(frames);
    expect(Math.max(...waits)).toBeLessThanOrEqual(2000);
    expect(Math.max(...gaps)).toBeLessThanOrEqual(1000);
    expect(status).toMatchObject({ state: "saved", buffered: 0 });
  }, 60_000);

  it("keeps samples whose buffer write failed and writes and sends them on the next tick", async () => {
    const clock = fakeTimers();
    const store = await newStore();
    const add = store.add.bind(store);
    let failing = true;
    store.add = async (sc, xs) => {
      if (failing) throw new Error("QuotaExceededError");
      return add(sc, xs);
    };
    const sent: number[][] = [];
    const sender = new SampleSender({
      store,
      timers: clock.timers,
      post: async (b) => {
        sent.push(b.samples.map((x) => x.frame));
        return { kind: "ok" };
      },
    });
    sender.start();
    sender.add(scope, samples(0, 2));
    await clock.advance(0);
    expect(sender.current).toMatchObject({ state: "unsaved", buffered: 3 });
    expect(sender.current.reason).toContain("QuotaExceededError");
    sender.add(scope, samples(2, 3, 0.7)); // frame 2 again: the newer sample wins
    failing = false;
    await clock.advance(1000);
    expect(sent).toEqual([[0, 1, 2, 3]]);
    expect(sender.current.state).toBe("saved");
    sender.stop();
  });

  it("(the page's old way: one transaction per animation frame falls further behind)", async () => {
    const { waits } = await play((sender, store, xs) => {
      sender.added(xs.length);
      void store.add(scope, xs);
    });
    expect(Math.max(...waits)).toBeGreaterThan(5000);
  }, 60_000);
});
