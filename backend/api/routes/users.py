from __future__ import annotations

from fastapi import APIRouter
from sqlalchemy import select

from backend.api.deps import AdminUser, SessionDep
from backend.errors import ApiError, not_found
from backend.models import User
from backend.schemas.base import Id
from backend.schemas.users import UserCreate, UserPublic, UsersPublic, UserUpdate
from backend.services import users

router = APIRouter(prefix="/users", tags=["users"])


@router.get("", response_model=UsersPublic)
def list_users(db: SessionDep, _admin: AdminUser) -> UsersPublic:
    rows = db.scalars(select(User).order_by(User.id)).all()
    return UsersPublic(items=[UserPublic.model_validate(u) for u in rows])


@router.post("", response_model=UserPublic, status_code=201)
def create_user(body: UserCreate, db: SessionDep, _admin: AdminUser) -> UserPublic:
    user = users.create_user(db, username=body.username, password=body.password, role=body.role)
    db.commit()
    return UserPublic.model_validate(user)


@router.patch("/{user_id}", response_model=UserPublic)
def update_user(user_id: Id, body: UserUpdate, db: SessionDep, _admin: AdminUser) -> UserPublic:
    """Change a role, (de)activate, or set a new password. Deactivating and a new password
    both end the user's browser sessions and revoke every API token of theirs."""
    user = db.get(User, user_id)
    if user is None:
        raise not_found(f"user {user_id}")
    if body.role is not None:
        user.role = body.role
    if body.is_active and user.imported and body.password is None:
        raise ApiError(
            422,
            "validation_error",
            f"body.is_active: {user.username} holds imported labels and has no password; "
            "send body.password with it to let them log in",
            details=[{"field": "body.is_active", "message": "an imported account needs a password first"}],
        )
    if body.is_active is not None:
        users.set_active(db, user=user, active=body.is_active)
    if body.password is not None:
        users.set_password(db, user=user, password=body.password)
        if user.imported:  # a real account from now on
            user.settings = {k: v for k, v in user.settings.items() if k != "imported"}
    db.commit()
    return UserPublic.model_validate(user)
