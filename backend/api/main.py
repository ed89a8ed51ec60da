from fastapi import APIRouter

from backend.api.routes import auth, health, projects, tokens, users

api_router = APIRouter(prefix="/api")
for module in (health, auth, users, tokens, projects):
    api_router.include_router(module.router)
