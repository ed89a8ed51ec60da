/** A reviewer's comment quoted in a sentence: its own closing period is the sentence's. */
export function quoted(comment: string): string {
  const text = comment.trim();
  return /[.!?…]$/.test(text) ? `“${text}”` : `“${text}”.`;
}
