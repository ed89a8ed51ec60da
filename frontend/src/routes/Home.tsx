import { HealthPanel } from "../components/HealthPanel/HealthPanel";

export function Home() {
  return (
    <section class="page" aria-labelledby="page-title">
      <h1 id="page-title">Overview</h1>
      <p>
        Replay drives, correct the driver like a backseat driver, and train steering policies from the
        feedback.
      </p>
      <HealthPanel />
    </section>
  );
}
