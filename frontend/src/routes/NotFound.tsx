import { Link } from "../components/Link/Link";

export function NotFound({ path }: { path: string }) {
  return (
    <section class="page" aria-labelledby="page-title">
      <h1 id="page-title">Page not found</h1>
      <p>
        Nothing lives at <code>{path}</code>. <Link href="/">Back to the overview</Link>.
      </p>
    </section>
  );
}
