import createClient from "openapi-fetch";
import { describe, expect, it, vi } from "vitest";
import { CSRF_HEADER, createAuthMiddleware, readCookie } from "./middleware";
import type { ApiError } from "./errors";
import type { paths } from "./schema";

// A fake fetch stands in for the server: these tests are about what the
// client sends and how it reacts, not about the backend.
function clientWith(status: number, cookies = "", code = "x") {
  const seen: Request[] = [];
  const fetch = vi.fn(async (request: Request) => {
    seen.push(request);
    if (status === 204) return new Response(null, { status });
    return new Response(JSON.stringify({ error: { code, message: "m", details: [] } }), {
      status,
      headers: { "Content-Type": "application/json" },
    });
  });
  const onSessionLost = vi.fn();
  const client = createClient<paths>({ baseUrl: "http://backseat.test", fetch });
  client.use(createAuthMiddleware({ getCookies: () => cookies, onSessionLost }));
  return { client, seen, onSessionLost };
}

describe("readCookie", () => {
  it("finds a cookie among others and decodes it", () => {
    expect(readCookie("a=1; backseat_csrf=t%2Bk; b=2", "backseat_csrf")).toBe("t+k");
  });
  it("does not match a cookie whose name only ends the same", () => {
    expect(readCookie("xbackseat_csrf=no", "backseat_csrf")).toBeNull();
  });
  it("is null without cookies", () => {
    expect(readCookie("", "backseat_csrf")).toBeNull();
  });
});

describe("auth middleware", () => {
  it("echoes the CSRF cookie on unsafe methods", async () => {
    const { client, seen } = clientWith(204, "backseat_csrf=abc123");
    await client.POST("/api/auth/logout");
    expect(seen[0]?.headers.get(CSRF_HEADER)).toBe("abc123");
  });

  it("sends no CSRF header on safe methods", async () => {
    const { client, seen } = clientWith(200, "backseat_csrf=abc123");
    await client.GET("/api/health");
    expect(seen[0]?.headers.has(CSRF_HEADER)).toBe(false);
  });

  it("reports a lost session on 401 and on a refused CSRF token", async () => {
    for (const [status, code] of [
      [401, "unauthorized"],
      [403, "csrf_failed"],
    ] as const) {
      const { client, onSessionLost } = clientWith(status, "", code);
      await client.GET("/api/auth/me");
      expect(onSessionLost).toHaveBeenCalledTimes(1);
      expect(onSessionLost.mock.calls[0]?.[0]).toBe(status);
    }
  });

  it("ignores a late 401 to a request sent before the user logged in again", async () => {
    let cookies = "backseat_csrf=old-session";
    const fetch = vi.fn(async () => {
      cookies = "backseat_csrf=new-session"; // the user logged in while this was in flight
      return new Response(JSON.stringify({ error: { code: "unauthorized", message: "m", details: [] } }), {
        status: 401,
        headers: { "Content-Type": "application/json" },
      });
    });
    const onSessionLost = vi.fn();
    const client = createClient<paths>({ baseUrl: "http://backseat.test", fetch });
    client.use(createAuthMiddleware({ getCookies: () => cookies, onSessionLost }));
    await client.GET("/api/auth/me");
    expect(onSessionLost).not.toHaveBeenCalled();
    await client.GET("/api/auth/me"); // sent and refused under the same (new) session
    expect(onSessionLost).toHaveBeenCalledTimes(1);
  });

  it("keeps the session on a role refusal", async () => {
    const { client, onSessionLost } = clientWith(403, "", "forbidden");
    const { error } = await client.GET("/api/users");
    expect((error as unknown as ApiError).error.code).toBe("forbidden");
    expect(onSessionLost).not.toHaveBeenCalled();
  });

  it("leaves a wrong-password 401 from the login endpoint to the form", async () => {
    const { client, onSessionLost } = clientWith(401);
    const { error, response } = await client.POST("/api/auth/login", {
      body: { username: "u", password: "p" },
    });
    expect(response.status).toBe(401);
    expect((error as unknown as ApiError).error.message).toBe("m");
    expect(onSessionLost).not.toHaveBeenCalled();
  });

  it("ignores other errors", async () => {
    const { client, onSessionLost } = clientWith(500);
    await client.GET("/api/health");
    expect(onSessionLost).not.toHaveBeenCalled();
  });
});
