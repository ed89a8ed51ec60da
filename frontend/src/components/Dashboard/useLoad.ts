// Moved to src/hooks/useLoad.ts. This type re-export only keeps components/Drives (another
// branch, merged separately) building until it imports from there; then delete this file.
export type { Loaded } from "../../hooks/useLoad";
