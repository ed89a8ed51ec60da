// One rule for a job's ETA, shown alike in "Recent jobs" and on the job's own page.

export interface JobTiming {
  status: string;
  progress: number;
  eta_s: number | null;
}

/**
 * Seconds left of a running job, or null when there is nothing true to tell: not running, no
 * estimate yet, or a zero while work remains (a row written before the trainer reported one).
 */
export function etaSeconds(job: JobTiming): number | null {
  if (job.status !== "running" || job.eta_s === null || !Number.isFinite(job.eta_s)) return null;
  if (job.eta_s <= 0 && job.progress < 1) return null;
  return job.eta_s;
}
