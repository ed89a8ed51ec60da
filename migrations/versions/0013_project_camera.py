"""projects.camera: the project's camera (frame size, geometry, crop) that imports are
checked against and training crops by (backseat.cameras); NULL: each format's default

Revision ID: 0013
Revises: 0012
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0013"
down_revision: str | None = "0012"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.add_column("projects", sa.Column("camera", sa.JSON(), nullable=True))


def downgrade() -> None:
    # in place (SQLite >= 3.35): a batch rebuild of the table would cascade into its children
    op.drop_column("projects", "camera")
