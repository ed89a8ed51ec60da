from __future__ import annotations

from fastapi import APIRouter
from sqlalchemy import select

from backend.api.deps import CurrentUser, SessionDep
from backend.models import ApiToken
from backend.schemas import ApiTokenCreate, ApiTokenCreated, ApiTokenPublic, ApiTokensPublic
from backend.services import users

router = APIRouter(prefix="/tokens", tags=["tokens"])


@router.get("", response_model=ApiTokensPublic)
def list_tokens(db: SessionDep, user: CurrentUser) -> ApiTokensPublic:
    rows = db.scalars(select(ApiToken).where(ApiToken.user_id == user.id).order_by(ApiToken.id)).all()
    return ApiTokensPublic(items=[ApiTokenPublic.model_validate(r) for r in rows])


@router.post("", response_model=ApiTokenCreated, status_code=201)
def create_token(body: ApiTokenCreate, db: SessionDep, user: CurrentUser) -> ApiTokenCreated:
    """Create a bearer token for scripts (``Authorization: Bearer bst_...``). Shown once."""
    token, row = users.create_api_token(db, user=user, name=body.name, expires_in_days=body.expires_in_days)
    db.commit()
    return ApiTokenCreated(token=token, **ApiTokenPublic.model_validate(row).model_dump())


@router.delete("/{token_id}", response_model=ApiTokenPublic)
def revoke_token(token_id: int, db: SessionDep, user: CurrentUser) -> ApiTokenPublic:
    row = users.revoke_api_token(db, user=user, token_id=token_id)
    db.commit()
    return ApiTokenPublic.model_validate(row)
