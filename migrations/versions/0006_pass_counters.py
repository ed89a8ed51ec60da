"""labeling_passes.n_batches, max_seq, labeled_frames: counters each stored batch keeps
current (the batch answer counted them per batch, a cost that grew with the pass)

Existing passes are backfilled from their batches and current corrections.

Revision ID: 0006
Revises: 0005
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0006"
down_revision: str | None = "0005"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

BACKFILL = (
    "UPDATE labeling_passes SET"
    " n_batches = (SELECT COUNT(*) FROM label_batches b WHERE b.pass_id = labeling_passes.id),"
    " max_seq = COALESCE((SELECT MAX(b.seq) FROM label_batches b WHERE b.pass_id = labeling_passes.id), -1),"
    " labeled_frames = (SELECT COUNT(DISTINCT c.frame_index) FROM corrections c"
    " WHERE c.pass_id = labeling_passes.id AND c.current = TRUE)"
)


def upgrade() -> None:
    # Plain ADD/DROP COLUMN, not batch mode: on SQLite batch mode recreates the table, and with
    # foreign keys enforced dropping the old one cascades into every batch and correction.
    op.add_column("labeling_passes", sa.Column("n_batches", sa.Integer(), server_default="0", nullable=False))
    op.add_column("labeling_passes", sa.Column("max_seq", sa.Integer(), server_default="-1", nullable=False))
    op.add_column(
        "labeling_passes", sa.Column("labeled_frames", sa.Integer(), server_default="0", nullable=False)
    )
    op.execute(BACKFILL)


def downgrade() -> None:
    for column in ("labeled_frames", "max_seq", "n_batches"):
        op.drop_column("labeling_passes", column)  # SQLite >= 3.35 drops a column in place
