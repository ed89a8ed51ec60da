import { LabelDrive } from "../components/Labeling/LabelDrive";
import { Queue } from "../components/Labeling/Queue";
import { useSession } from "../hooks/session";
import { useLocation } from "../router";

/** /label: the annotator's queue; /label/<drive id>: replay and label that drive. */
export function Label() {
  const { path, query } = useLocation();
  const { state } = useSession();
  const match = /^\/label\/(\d+)\/?$/.exec(path);
  if (state.status !== "authenticated") return null;
  const reviewOf = query.get("review");
  if (match)
    return (
      <LabelDrive
        key={`${match[1]}:${reviewOf ?? ""}`}
        driveId={Number(match[1])}
        user={state.user}
        reviewOf={reviewOf}
      />
    );
  return <Queue />;
}
