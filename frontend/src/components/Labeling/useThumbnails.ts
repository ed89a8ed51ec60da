import { useEffect, useState } from "preact/hooks";
import { thumbnailStrip } from "../../lib/labeling/client";
import type { ThumbStrip } from "../../lib/labeling/thumbnails";
import type { Session } from "./useLabelingSession";

/** The timeline's thumbnail strip (none for a telemetry-only drive, or while it loads). */
export function useThumbnails(session: Session | null): ThumbStrip | null {
  const [thumbs, setThumbs] = useState<ThumbStrip | null>(null);
  useEffect(() => {
    const s = session;
    if (!s?.drive.hasImages) return;
    let stale = false;
    thumbnailStrip(s.drive.id).then(
      (t) => !stale && setThumbs(t),
      () => {},
    );
    return () => {
      stale = true;
    };
  }, [session]);
  return thumbs;
}
