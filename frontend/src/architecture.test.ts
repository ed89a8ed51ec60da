// The frontend's shape, checked on every `npm test` (make test): components stay small, and
// only the resource clients in src/api/ write the API's paths (a component calls
// drivesApi.list(...), never api.GET("/api/...")). A file over the limit or a path written
// elsewhere fails here; an exception is listed below with its reason, to be converted.

import ts from "typescript";
import { describe, expect, it } from "vitest";

/** Every source file under src/ (not tests, not the generated schema), by path from src/. */
const SOURCES: Record<string, string> = Object.fromEntries(
  Object.entries(
    import.meta.glob<string>(["./**/*.{ts,tsx}", "!./**/*.test.{ts,tsx}", "!./**/*.d.ts"], {
      query: "?raw",
      import: "default",
      eager: true,
    }),
  ).map(([path, text]) => [path.replace(/^\.\//, ""), text]),
);

/** A component file (src/components, src/routes) may have at most this many lines. */
const MAX_COMPONENT_LINES = 300;

/** Files exempt from MAX_COMPONENT_LINES for now, by path, with why (none left): remove an entry once split. */
const LENGTH_EXCEPTIONS: Record<string, string> = {};

/** Files that still write API paths, by path, with why (none left): to be moved onto the
 * resource clients in src/api/. */
const PATH_EXCEPTIONS: Record<string, string> = {};

/** The string and template literals of a file's code (not its comments, not its types) that hold "/api/". */
export function apiPathLiterals(file: string, text: string): string[] {
  if (!text.includes("/api/")) return []; // most files: no need to parse them
  const source = ts.createSourceFile(file, text, ts.ScriptTarget.Latest, true, ts.ScriptKind.TSX);
  const found: string[] = [];
  const visit = (node: ts.Node): void => {
    if (ts.isTypeNode(node) || ts.isImportDeclaration(node) || ts.isExportDeclaration(node)) return;
    if (
      ts.isStringLiteralLike(node) ||
      ts.isTemplateHead(node) ||
      ts.isTemplateMiddle(node) ||
      ts.isTemplateTail(node)
    ) {
      if (node.text.includes("/api/")) {
        const { line } = source.getLineAndCharacterOfPosition(node.getStart());
        found.push(`${line + 1}: ${node.getText()}`);
      }
    }
    ts.forEachChild(node, visit);
  };
  visit(source);
  return found;
}

describe("frontend architecture", () => {
  const files = Object.entries(SOURCES).map(([path, text]) => ({ path, text }));

  const lines = (text: string) => text.split("\n").length - (text.endsWith("\n") ? 1 : 0);

  it("keeps each component file under the line limit", () => {
    const over = files
      .filter((f) => f.path.startsWith("components/") || f.path.startsWith("routes/"))
      .filter((f) => lines(f.text) > MAX_COMPONENT_LINES && !(f.path in LENGTH_EXCEPTIONS))
      .map((f) => `${f.path}: ${lines(f.text)} lines (limit ${MAX_COMPONENT_LINES}): split it`);
    expect(over).toEqual([]);
  });

  it("writes API paths only in the resource clients under src/api/", () => {
    const offenders = files
      .filter((f) => !f.path.startsWith("api/") && !(f.path in PATH_EXCEPTIONS))
      .flatMap((f) => apiPathLiterals(f.path, f.text).map((hit) => `${f.path}:${hit}`));
    expect(offenders).toEqual([]);
  });

  it("lists no exception that is no longer needed", () => {
    const byPath = new Map(files.map((f) => [f.path, f.text]));
    const stale = [
      ...Object.keys(PATH_EXCEPTIONS).filter((p) => apiPathLiterals(p, byPath.get(p) ?? "").length === 0),
      ...Object.keys(LENGTH_EXCEPTIONS).filter((p) => lines(byPath.get(p) ?? "") <= MAX_COMPONENT_LINES),
    ];
    expect(stale).toEqual([]);
  });

  it("finds a path written in code, not one in a comment or a type", () => {
    const code = [
      "// GET /api/projects (a comment)",
      'type T = paths["/api/projects"];',
      'const a = api.GET("/api/projects");',
      "const b = `/api/models/${id}/artifact`;",
      "const c = `${scheme}://${host}/api/projects/${id}/sim-drive`;",
    ].join("\n");
    expect(apiPathLiterals("x.ts", code).map((hit) => hit.split(":")[0])).toEqual(["3", "4", "5"]);
  });
});
