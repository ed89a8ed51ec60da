/** A job or evaluation in one of these states is done: nothing more to poll. */
export const TERMINAL = ["succeeded", "failed", "cancelled"];
