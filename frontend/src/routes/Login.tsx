import { useState } from "preact/hooks";
import { HealthPanel } from "../components/HealthPanel/HealthPanel";
import { useSession } from "../hooks/session";

export function Login() {
  const { login } = useSession();
  const [username, setUsername] = useState("");
  const [password, setPassword] = useState("");
  const [error, setError] = useState<string | null>(null);
  const [busy, setBusy] = useState(false);

  const onSubmit = async (event: Event) => {
    event.preventDefault();
    setBusy(true);
    setError(null);
    try {
      const message = await login(username, password);
      // On success the session changes and <App> moves on to ?next=.
      if (message) setError(message);
    } catch {
      setError("The API cannot be reached.");
    } finally {
      setBusy(false);
    }
  };

  return (
    <main class="login">
      <form class="card login__form" onSubmit={onSubmit} aria-labelledby="login-title">
        <h1 id="login-title">Log in to Backseat</h1>
        <label for="login-username">Username</label>
        <input
          id="login-username"
          name="username"
          autoComplete="username"
          required
          value={username}
          onInput={(event) => setUsername(event.currentTarget.value)}
        />
        <label for="login-password">Password</label>
        <input
          id="login-password"
          name="password"
          type="password"
          autoComplete="current-password"
          required
          value={password}
          onInput={(event) => setPassword(event.currentTarget.value)}
        />
        {error && (
          <p class="error" role="alert">
            {error}
          </p>
        )}
        <button type="submit" class="button" disabled={busy}>
          {busy ? "Logging in…" : "Log in"}
        </button>
      </form>
      <div class="card login__health">
        <HealthPanel compact />
      </div>
    </main>
  );
}
