from __future__ import annotations

from fastapi import APIRouter, Request
from sqlalchemy import select

from backend.api.deps import CurrentUser, SessionDep, SettingsDep
from backend.core.config import Settings
from backend.errors import ApiError
from backend.models import ApiToken
from backend.schemas.base import Id
from backend.schemas.tokens import ApiTokenCreate, ApiTokenCreated, ApiTokenPublic, ApiTokensPublic
from backend.services import users

router = APIRouter(prefix="/tokens", tags=["tokens"])


@router.get("", response_model=ApiTokensPublic)
def list_tokens(db: SessionDep, user: CurrentUser, settings: SettingsDep) -> ApiTokensPublic:
    rows = db.scalars(select(ApiToken).where(ApiToken.user_id == user.id).order_by(ApiToken.id)).all()
    return ApiTokensPublic(items=[_public(r, settings) for r in rows])


def _public(row: ApiToken, settings: Settings) -> ApiTokenPublic:
    fields = {name: getattr(row, name) for name in ApiTokenPublic.model_fields}
    return ApiTokenPublic(**{**fields, "expires_at": users.token_expires_at(row, settings=settings)})


@router.post("", response_model=ApiTokenCreated, status_code=201)
def create_token(
    body: ApiTokenCreate, request: Request, db: SessionDep, user: CurrentUser, settings: SettingsDep
) -> ApiTokenCreated:
    """Create a bearer token for scripts (``Authorization: Bearer bst_...``). Shown once.
    Every token expires: at most ``BACKSEAT_API_TOKEN_MAX_DAYS`` (90 by default) from now,
    which is also the default; a longer lifetime is refused (422). Only a logged-in browser
    session creates tokens: a request with a bearer token gets 403, so a leaked token cannot
    mint its own successor and stops working when it expires or is revoked."""
    if getattr(request.state, "browser_session", None) is None:
        raise ApiError(
            403,
            "forbidden",
            "an API token cannot create tokens; log in (the Admin page's API tokens) to create one",
        )
    token, row = users.create_api_token(
        db, user=user, name=body.name, expires_in_days=body.expires_in_days, settings=settings
    )
    db.commit()
    return ApiTokenCreated(token=token, **_public(row, settings).model_dump())


@router.delete("/{token_id}", response_model=ApiTokenPublic)
def revoke_token(token_id: Id, db: SessionDep, user: CurrentUser, settings: SettingsDep) -> ApiTokenPublic:
    row = users.revoke_api_token(db, user=user, token_id=token_id)
    db.commit()
    return _public(row, settings)
