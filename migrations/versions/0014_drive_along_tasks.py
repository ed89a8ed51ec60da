"""drive_along_tasks: a live round's work, queued to annotators (or the synthetic
intervener): drive along with the round's model on a track for some minutes

Revision ID: 0014
Revises: 0013
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0014"
down_revision: str | None = "0013"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "drive_along_tasks",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("round_id", sa.Integer(), nullable=False),
        sa.Column("project_id", sa.Integer(), nullable=False),
        sa.Column("position", sa.Integer(), nullable=False),
        sa.Column("user_id", sa.Integer(), nullable=True),
        sa.Column("intervener", sa.String(length=32), nullable=True),
        sa.Column("model_id", sa.Integer(), nullable=True),
        sa.Column("track", sa.String(length=32), nullable=False),
        sa.Column("seed", sa.Integer(), nullable=False),
        sa.Column("minutes", sa.Float(), nullable=False),
        sa.Column("driven_s", sa.Float(), nullable=False),
        sa.Column("drive_ids", sa.JSON(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("completed_at", sa.DateTime(timezone=True), nullable=True),
        sa.ForeignKeyConstraint(
            ["round_id"], ["rounds.id"], name=op.f("fk_drive_along_tasks_round_id_rounds"), ondelete="CASCADE"
        ),
        sa.ForeignKeyConstraint(
            ["project_id"],
            ["projects.id"],
            name=op.f("fk_drive_along_tasks_project_id_projects"),
            ondelete="CASCADE",
        ),
        sa.ForeignKeyConstraint(
            ["user_id"], ["users.id"], name=op.f("fk_drive_along_tasks_user_id_users"), ondelete="CASCADE"
        ),
        sa.ForeignKeyConstraint(
            ["model_id"],
            ["models.id"],
            name=op.f("fk_drive_along_tasks_model_id_models"),
            ondelete="SET NULL",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_drive_along_tasks")),
        sa.UniqueConstraint("round_id", "position", name="uq_drive_along_tasks_round_position"),
    )
    for column in ("round_id", "project_id", "user_id"):
        op.create_index(op.f(f"ix_drive_along_tasks_{column}"), "drive_along_tasks", [column], unique=False)


def downgrade() -> None:
    for column in ("user_id", "project_id", "round_id"):
        op.drop_index(op.f(f"ix_drive_along_tasks_{column}"), table_name="drive_along_tasks")
    op.drop_table("drive_along_tasks")
