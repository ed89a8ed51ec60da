// The local buffer of correction samples, in IndexedDB so that nothing is lost
// when the network, the server or the tab goes away.
//
// Two object stores:
// - "pending": samples not yet put in a batch, keyed [scope, frame], so a
//   newer sample for the same frame replaces an unsent older one;
// - "batches": batches cut from "pending" with their client batch id and
//   sequence number fixed BEFORE the first send, so every retry, also after a
//   reload, resends the very same batch and the server stores it once.
// Cutting a batch moves samples from one store to the other in one
// transaction. A batch leaves the buffer only when the server acknowledged it.

import type { Sample } from "./sampler";

/** Which labeling pass samples belong to. */
export interface Scope {
  driveId: number;
  passId: number;
}

export interface Batch extends Scope {
  clientBatchId: string;
  seq: number;
  samples: Sample[];
  createdAt: number;
  /** The take all its samples belong to (a batch never mixes takes); null: not known. */
  take?: number | null;
}

export interface PendingSample extends Sample {
  scope: string;
  driveId: number;
  passId: number;
}

export function scopeKey({ driveId, passId }: Scope): string {
  return `${driveId}:${passId}`;
}

export interface SampleStore {
  add(scope: Scope, samples: Sample[]): Promise<void>;
  /** Cuts a batch of up to `max` samples of one scope (the oldest scope first), or null if none are pending. */
  cutBatch(max: number, newId: () => string): Promise<Batch | null>;
  /** Batches not yet acknowledged, oldest first. */
  batches(): Promise<Batch[]>;
  ack(clientBatchId: string): Promise<void>;
  /** Samples waiting in the buffer: pending plus those in unacknowledged batches. */
  count(): Promise<number>;
  /** The sequence number the scope's next batch takes (0 for a new pass, as the server counts). */
  nextSeq(scope: Scope): Promise<number>;
  /** Moves the scope's sequence up to at least `seq` (the server's last seq + 1, say). */
  raiseSeq(scope: Scope, seq: number): Promise<void>;
  /** Gives an unacknowledged batch another sequence number (the server had its number from another tab). */
  renumber(clientBatchId: string, seq: number): Promise<void>;
}

const DB_VERSION = 1;

function req<T>(r: IDBRequest<T>): Promise<T> {
  return new Promise((resolve, reject) => {
    r.onsuccess = () => resolve(r.result);
    r.onerror = () => reject(r.error);
  });
}

function done(tx: IDBTransaction): Promise<void> {
  return new Promise((resolve, reject) => {
    tx.oncomplete = () => resolve();
    tx.onerror = () => reject(tx.error);
    tx.onabort = () => reject(tx.error ?? new Error("IndexedDB transaction aborted"));
  });
}

export function openDb(name: string, factory: IDBFactory = indexedDB): Promise<IDBDatabase> {
  return new Promise((resolve, reject) => {
    const open = factory.open(name, DB_VERSION);
    open.onupgradeneeded = () => {
      const db = open.result;
      db.createObjectStore("pending", { keyPath: ["scope", "frame"] });
      const batches = db.createObjectStore("batches", { keyPath: "clientBatchId" });
      batches.createIndex("createdAt", "createdAt");
      db.createObjectStore("meta");
    };
    open.onsuccess = () => resolve(open.result);
    open.onerror = () => reject(open.error);
    open.onblocked = () => reject(new Error(`IndexedDB ${name} is blocked by another tab`));
  });
}

/** The buffer of one annotator in this browser (one database per user). */
export class IdbSampleStore implements SampleStore {
  constructor(private readonly db: IDBDatabase) {}

  static async open(userId: number, factory?: IDBFactory): Promise<IdbSampleStore> {
    return new IdbSampleStore(await openDb(`backseat-labeling-u${userId}`, factory));
  }

  async add(scope: Scope, samples: Sample[]): Promise<void> {
    if (samples.length === 0) return;
    const tx = this.db.transaction("pending", "readwrite");
    const store = tx.objectStore("pending");
    const key = scopeKey(scope);
    for (const s of samples) {
      const row: PendingSample = { ...s, scope: key, driveId: scope.driveId, passId: scope.passId };
      store.put(row);
    }
    await done(tx);
  }

  async cutBatch(max: number, newId: () => string): Promise<Batch | null> {
    const tx = this.db.transaction(["pending", "batches", "meta"], "readwrite");
    const pending = tx.objectStore("pending");
    const all = (await req(pending.getAll())) as PendingSample[];
    if (all.length === 0) {
      await done(tx);
      return null;
    }
    // One scope and one take per batch: those of the oldest sample.
    let oldest = all[0] as PendingSample;
    for (const s of all) if (s.t < oldest.t) oldest = s;
    const take = oldest.take ?? null;
    const rows = all
      .filter((s) => s.scope === oldest.scope && (s.take ?? null) === take)
      .sort((a, b) => a.frame - b.frame)
      .slice(0, max);
    const meta = tx.objectStore("meta");
    const seqKey = `seq:${oldest.scope}`;
    const seq = ((await req(meta.get(seqKey))) as number | undefined) ?? 0;
    meta.put(seq + 1, seqKey);
    const batch: Batch = {
      driveId: oldest.driveId,
      passId: oldest.passId,
      clientBatchId: newId(),
      seq,
      samples: rows.map(({ frame, c, t }) => ({ frame, c, t })),
      createdAt: Date.now(),
      take,
    };
    tx.objectStore("batches").put(batch);
    for (const s of rows) pending.delete([s.scope, s.frame]);
    await done(tx);
    return batch;
  }

  async batches(): Promise<Batch[]> {
    const tx = this.db.transaction("batches", "readonly");
    const rows = (await req(tx.objectStore("batches").index("createdAt").getAll())) as Batch[];
    await done(tx);
    return rows.sort((a, b) => a.createdAt - b.createdAt || a.seq - b.seq);
  }

  async ack(clientBatchId: string): Promise<void> {
    const tx = this.db.transaction("batches", "readwrite");
    tx.objectStore("batches").delete(clientBatchId);
    await done(tx);
  }

  async count(): Promise<number> {
    const tx = this.db.transaction(["pending", "batches"], "readonly");
    const pending = await req(tx.objectStore("pending").count());
    const batches = (await req(tx.objectStore("batches").getAll())) as Batch[];
    await done(tx);
    return pending + batches.reduce((n, b) => n + b.samples.length, 0);
  }

  async nextSeq(scope: Scope): Promise<number> {
    const tx = this.db.transaction("meta", "readonly");
    const seq = (await req(tx.objectStore("meta").get(`seq:${scopeKey(scope)}`))) as number | undefined;
    await done(tx);
    return seq ?? 0;
  }

  async raiseSeq(scope: Scope, seq: number): Promise<void> {
    const tx = this.db.transaction("meta", "readwrite");
    const meta = tx.objectStore("meta");
    const key = `seq:${scopeKey(scope)}`;
    const cur = ((await req(meta.get(key))) as number | undefined) ?? 0;
    if (seq > cur) meta.put(seq, key);
    await done(tx);
  }

  async renumber(clientBatchId: string, seq: number): Promise<void> {
    const tx = this.db.transaction(["batches", "meta"], "readwrite");
    const batches = tx.objectStore("batches");
    const batch = (await req(batches.get(clientBatchId))) as Batch | undefined;
    if (batch) {
      batches.put({ ...batch, seq });
      const meta = tx.objectStore("meta");
      const key = `seq:${scopeKey(batch)}`;
      const cur = ((await req(meta.get(key))) as number | undefined) ?? 0;
      if (seq + 1 > cur) meta.put(seq + 1, key);
    }
    await done(tx);
  }

  close(): void {
    this.db.close();
  }
}
