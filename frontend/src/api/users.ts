// Accounts (admins) and the caller's API tokens.
import { api, type BodyOf } from "./client";

export const usersApi = {
  list: () => api.GET("/api/users"),
  create: (body: BodyOf<"/api/users", "post">) => api.POST("/api/users", { body }),
  update: (userId: number, body: BodyOf<"/api/users/{user_id}", "patch">) =>
    api.PATCH("/api/users/{user_id}", { params: { path: { user_id: userId } }, body }),
};

export const tokensApi = {
  list: () => api.GET("/api/tokens"),
  create: (body: BodyOf<"/api/tokens", "post">) => api.POST("/api/tokens", { body }),
  remove: (tokenId: number) =>
    api.DELETE("/api/tokens/{token_id}", { params: { path: { token_id: tokenId } } }),
};
