"""label_batches.take: the client's id of the take (one press of play while recording) a batch
belongs to, so the labeling page rebuilds "Undo last take" from the server after a reload

Revision ID: 0012
Revises: 0011
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0012"
down_revision: str | None = "0011"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.add_column("label_batches", sa.Column("take", sa.BigInteger(), nullable=True))


def downgrade() -> None:
    # in place (SQLite >= 3.35): a batch rebuild of the table would cascade into its children
    op.drop_column("label_batches", "take")
