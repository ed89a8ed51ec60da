// The session: who is signed in, log in, log out.
import { api } from "./client";

export const authApi = {
  me: () => api.GET("/api/auth/me"),
  login: (username: string, password: string) =>
    api.POST("/api/auth/login", { body: { username, password } }),
  logout: () => api.POST("/api/auth/logout"),
};
