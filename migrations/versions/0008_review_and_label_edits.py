"""Review of labeling passes (approved / rejected with a comment) and label_edits: undo and
clear of an annotator's labels on a frame range, recorded as edits that move ``current``
between kept samples (nothing deleted)

Revision ID: 0008
Revises: 0007
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0008"
down_revision: str | None = "0007"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    # Plain ADD COLUMN, not batch mode (see 0006): no foreign key on reviewed_by for that reason.
    op.add_column("labeling_passes", sa.Column("review_status", sa.String(length=16), nullable=True))
    op.add_column(
        "labeling_passes", sa.Column("review_comment", sa.Text(), server_default="", nullable=False)
    )
    op.add_column("labeling_passes", sa.Column("reviewed_by", sa.Integer(), nullable=True))
    op.add_column("labeling_passes", sa.Column("reviewed_at", sa.DateTime(timezone=True), nullable=True))
    op.create_table(
        "label_edits",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("drive_id", sa.Integer(), nullable=False),
        sa.Column("user_id", sa.Integer(), nullable=False),
        sa.Column("kind", sa.String(length=16), nullable=False),
        sa.Column("start", sa.Integer(), nullable=False),
        sa.Column("end", sa.Integer(), nullable=False),
        sa.Column("changes", sa.JSON(), nullable=False),
        sa.Column("undoes", sa.Integer(), nullable=True),
        sa.Column("undone", sa.Boolean(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(
            ["drive_id"], ["drives.id"], name="fk_label_edits_drive_id_drives", ondelete="CASCADE"
        ),
        sa.ForeignKeyConstraint(
            ["user_id"], ["users.id"], name="fk_label_edits_user_id_users", ondelete="CASCADE"
        ),
        sa.PrimaryKeyConstraint("id", name="pk_label_edits"),
    )
    op.create_index("ix_label_edits_drive_id", "label_edits", ["drive_id"], unique=False)


def downgrade() -> None:
    op.drop_index("ix_label_edits_drive_id", table_name="label_edits")
    op.drop_table("label_edits")
    for column in ("reviewed_at", "reviewed_by", "review_comment", "review_status"):
        op.drop_column("labeling_passes", column)  # SQLite >= 3.35 drops a column in place
