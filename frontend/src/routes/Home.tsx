import { HealthPanel } from "../components/HealthPanel/HealthPanel";
import { NextSteps } from "../components/Overview/NextSteps";
import "../components/Overview/overview.css";
import { useSession } from "../hooks/session";

export function Home() {
  const { state } = useSession();
  const user = state.status === "authenticated" ? state.user : null;
  return (
    <section class="page" aria-labelledby="page-title">
      <h1 id="page-title">Overview</h1>
      <p>
        Replay drives, correct the driver like a backseat driver, and train steering policies from the
        feedback.
      </p>
      {user && <NextSteps user={user} />}
      {user?.role === "admin" && <HealthPanel />}
    </section>
  );
}
