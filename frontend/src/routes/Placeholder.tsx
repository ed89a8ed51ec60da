import type { ComponentType } from "preact";

/** A page that is not built yet: its title and what it will hold. */
export function placeholder(title: string, purpose: string): ComponentType {
  const Page = () => (
    <section class="page" aria-labelledby="page-title">
      <h1 id="page-title">{title}</h1>
      <p>{purpose}</p>
      <p class="muted">Not built yet.</p>
    </section>
  );
  Page.displayName = `${title}Page`;
  return Page;
}
