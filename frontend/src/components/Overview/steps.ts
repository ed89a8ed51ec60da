// The Overview checklist's rules that read more than one number.

/** The "Assign drives" step from the team progress (GET /api/projects/{id}/team). */
export function assignStep(drives: { n_assigned: number }[]): { done: boolean; text: string } {
  const assigned = drives.filter((d) => d.n_assigned > 0).length;
  if (!assigned)
    return { done: false, text: "Assign drives to annotators (k per drive to measure agreement)." };
  const n = drives.length;
  return { done: true, text: `${assigned} of ${n} drive${n === 1 ? "" : "s"} assigned to annotators.` };
}
