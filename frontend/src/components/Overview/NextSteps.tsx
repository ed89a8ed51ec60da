import { useEffect, useState } from "preact/hooks";
import { type UserPublic } from "../../api/client";
import { datasetsApi } from "../../api/datasets";
import { drivesApi } from "../../api/drives";
import { modelsApi } from "../../api/models";
import { passesApi } from "../../api/passes";
import { projectsApi } from "../../api/projects";
import { roundsApi } from "../../api/rounds";
import type { QueueItem } from "../../lib/labeling/api";
import { labelingApi } from "../../lib/labeling/client";
import { quoted } from "../../lib/quote";
import { Link } from "../Link/Link";
import { assignStep } from "./steps";

interface Step {
  done: boolean;
  text: string;
  href: string;
  action: string;
}

/** What an admin has set up so far, read from the API, as a checklist with the next step first. */
function useAdminSteps(): Step[] | null {
  const [steps, setSteps] = useState<Step[] | null>(null);
  useEffect(() => {
    let stale = false;
    (async () => {
      const projects = (await projectsApi.list()).data?.items ?? [];
      const p = projects[0];
      const [members, drives, datasets, reviews, models, rounds, team] = p
        ? await Promise.all([
            projectsApi.members(p.id),
            drivesApi.list(p.id),
            datasetsApi.list(p.id),
            passesApi.reviews(p.id),
            modelsApi.list(p.id),
            roundsApi.list(p.id),
            projectsApi.team(p.id),
          ])
        : [null, null, null, null, null, null, null];
      const annotators = (members?.data?.items ?? []).filter((m) => m.role === "annotator").length;
      const nDrives = drives?.data?.items.length ?? 0;
      const pending = reviews?.data?.items.length ?? 0;
      const ready = (datasets?.data?.items ?? []).filter((d) => d.status === "ready").length;
      const nModels = models?.data?.items.length ?? 0;
      const nRounds = rounds?.data?.items.filter((r) => r.status === "succeeded").length ?? 0;
      const assign = assignStep(team?.data?.drives ?? []);
      if (stale) return;
      setSteps([
        {
          done: !!p,
          text: p ? `Project “${p.name}” exists.` : "Create a project.",
          href: "/admin",
          action: "Admin",
        },
        {
          done: annotators > 0,
          text: annotators
            ? `${annotators} annotator${annotators === 1 ? "" : "s"} in the project.`
            : "Add user accounts and make them annotators of the project.",
          href: "/admin",
          action: "Admin",
        },
        {
          done: nDrives > 0,
          text: nDrives ? `${nDrives} drive${nDrives === 1 ? "" : "s"} uploaded.` : "Upload recorded drives.",
          href: "/drives",
          action: "Drives",
        },
        {
          ...assign,
          href: "/drives",
          action: "Assign",
        },
        {
          done: pending === 0 && nDrives > 0,
          text: pending
            ? `${pending} completed pass${pending === 1 ? "" : "es"} to review.`
            : "Review passes as annotators complete them.",
          href: "/review",
          action: "Review",
        },
        {
          done: ready > 0,
          text: ready
            ? `${ready} dataset snapshot${ready === 1 ? "" : "s"} ready.`
            : "Freeze a dataset snapshot of the (approved) labels.",
          href: "/datasets",
          action: "Datasets",
        },
        {
          done: nModels > 0,
          text: nModels
            ? `${nModels} model${nModels === 1 ? "" : "s"} trained.`
            : "Train a policy on a snapshot (the smoke preset takes seconds).",
          href: "/jobs",
          action: "Jobs",
        },
        {
          done: nRounds > 0,
          text: nRounds
            ? `${nRounds} round${nRounds === 1 ? "" : "s"} of the model's own drives labeled.`
            : "Label the model's own drives: start round 1 (train, evaluate, roll out, label).",
          href: "/rounds",
          action: "Rounds",
        },
      ]);
    })().catch(() => !stale && setSteps([]));
    return () => {
      stale = true;
    };
  }, []);
  return steps;
}

function AdminSteps() {
  const steps = useAdminSteps();
  if (!steps) return <p role="status">Checking what is set up…</p>;
  const next = steps.findIndex((s) => !s.done);
  return (
    <ol class="steps" aria-label="Getting started">
      {steps.map((s, i) => (
        <li key={s.text} class={s.done ? "steps__done" : i === next ? "steps__next" : ""}>
          <span aria-hidden="true">{s.done ? "✓" : i === next ? "→" : "·"}</span> {s.text}{" "}
          {/* "go", not the page's name: the navigation already has a link of that name. */}
          <Link href={s.href} class={i === next ? "button button--small" : ""} title={`${s.action} page`}>
            go
          </Link>
        </li>
      ))}
    </ol>
  );
}

function AnnotatorSteps() {
  const [queue, setQueue] = useState<QueueItem[] | null>(null);
  useEffect(() => {
    labelingApi.queue().then(setQueue, () => setQueue([]));
  }, []);
  if (!queue) return <p role="status">Loading your queue…</p>;
  const back = queue.filter((q) => q.reviewStatus === "rejected");
  const todo = queue.filter((q) => !q.completed);
  const next = back[0] ?? todo[0];
  return (
    <div aria-label="Your next steps" role="region">
      {queue.length === 0 && (
        <p>
          No drives are assigned to you yet: an admin of your project assigns them. They will show up under
          Label.
        </p>
      )}
      {back.length > 0 && (
        <p class="error">
          {back.length} drive{back.length === 1 ? "" : "s"} sent back by a reviewer:{" "}
          {quoted(back[0]?.reviewComment ?? "")}
        </p>
      )}
      {queue.length > 0 && (
        <p>
          {todo.length} of {queue.length} assigned drive{queue.length === 1 ? "" : "s"} to label.{" "}
          {next ? (
            <Link class="button" href={`/label/${next.driveId}`}>
              Next drive: {next.name}
            </Link>
          ) : (
            "All done for now."
          )}
        </p>
      )}
      <p class="muted">
        On a drive: connect a gamepad (or use ← →), press Space to play and hold the stick toward where the
        car should steer more; press ? for every shortcut. Corrections save by themselves; mark the drive
        complete when you are done.
      </p>
    </div>
  );
}

/** The Overview's "what to do next", per role. */
export function NextSteps({ user }: { user: UserPublic }) {
  return (
    <section class="section" aria-labelledby="next-title">
      <h2 id="next-title">
        {user.role === "admin"
          ? "Getting started"
          : user.role === "annotator"
            ? "Your next steps"
            : "What you can see"}
      </h2>
      {user.role === "admin" && <AdminSteps />}
      {user.role === "annotator" && <AnnotatorSteps />}
      {user.role === "viewer" && (
        <p>
          You can follow the team's labeling on the <Link href="/dashboard">Dashboard</Link>, the snapshots on{" "}
          <Link href="/datasets">Datasets</Link> and the trained policies on{" "}
          <Link href="/models">Models</Link>.
        </p>
      )}
    </section>
  );
}
