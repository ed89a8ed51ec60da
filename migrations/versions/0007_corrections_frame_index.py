"""ix_corrections_drive_current_frame: the current samples of a drive in frame order, so the
team dashboard counts the frames a shared drive's annotators labeled from the index alone
(COUNT(DISTINCT frame_index) read in order, no sort of the samples)

Revision ID: 0007
Revises: 0006
"""

from collections.abc import Sequence

from alembic import op

revision: str = "0007"
down_revision: str | None = "0006"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

NAME = "ix_corrections_drive_current_frame"


def upgrade() -> None:
    # Plain CREATE INDEX, not batch mode: on SQLite batch mode would rebuild the table.
    op.create_index(NAME, "corrections", ["drive_id", "current", "frame_index"], unique=False)


def downgrade() -> None:
    op.drop_index(NAME, table_name="corrections")
