"""project_id on jobs, grids, models and evaluations: only a project's members see them

Existing rows are backfilled from what they point at: a training job from its dataset
snapshot, a model from its snapshot or training job, an evaluation from its model, an
evaluation job from its evaluation (or parent job), a grid from its jobs. Rows that point at
nothing left (never the case through the API) go to a new project without members, which
only admins see, rather than to a project whose members never could.

On SQLite, making the column NOT NULL with a foreign key recreates each table; with foreign
keys enforced, dropping the old table would cascade into (or null) the rows that point at it
(job metrics, evaluations, trials), so enforcement is off for the duration and the result is
checked with ``PRAGMA foreign_key_check`` before it is turned back on.

Revision ID: 0005
Revises: 0004
"""

from collections.abc import Sequence
from datetime import UTC, datetime

import sqlalchemy as sa
from alembic import op

revision: str = "0005"
down_revision: str | None = "0004"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

TABLES = ("grids", "jobs", "models", "evaluations")
UNASSIGNED = "unassigned (before project-scoped jobs)"

BACKFILL = (
    # training jobs: their snapshot
    "UPDATE jobs SET project_id = "
    "(SELECT s.project_id FROM dataset_snapshots s WHERE s.id = jobs.snapshot_id)"
    " WHERE project_id IS NULL AND snapshot_id IS NOT NULL",
    # models: their snapshot, else their training job
    "UPDATE models SET project_id = "
    "(SELECT s.project_id FROM dataset_snapshots s WHERE s.id = models.snapshot_id)"
    " WHERE project_id IS NULL AND snapshot_id IS NOT NULL",
    "UPDATE models SET project_id = "
    "(SELECT j.project_id FROM jobs j WHERE j.id = models.job_id)"
    " WHERE project_id IS NULL AND job_id IS NOT NULL",
    # evaluations: their model
    "UPDATE evaluations SET project_id = "
    "(SELECT m.project_id FROM models m WHERE m.id = evaluations.model_id)"
    " WHERE project_id IS NULL",
    # evaluation jobs: their evaluation, else the training job that queued them
    "UPDATE jobs SET project_id = "
    "(SELECT e.project_id FROM evaluations e WHERE e.job_id = jobs.id)"
    " WHERE project_id IS NULL",
    "UPDATE jobs SET project_id = "
    "(SELECT p.project_id FROM jobs p WHERE p.id = jobs.parent_id)"
    " WHERE project_id IS NULL AND parent_id IS NOT NULL",
    # grids: their jobs; then models of a grid still unattributed
    "UPDATE grids SET project_id = "
    "(SELECT MIN(j.project_id) FROM jobs j WHERE j.grid_id = grids.id)"
    " WHERE project_id IS NULL",
    "UPDATE models SET project_id = "
    "(SELECT g.project_id FROM grids g WHERE g.id = models.grid_id)"
    " WHERE project_id IS NULL AND grid_id IS NOT NULL",
    "UPDATE evaluations SET project_id = "
    "(SELECT m.project_id FROM models m WHERE m.id = evaluations.model_id)"
    " WHERE project_id IS NULL",
)


def _sqlite_foreign_keys(on: bool) -> None:
    """PRAGMA foreign_keys is a no-op inside a transaction: end it, switch, begin again. At
    the start the transaction holds only finished migrations (stamped); at the end only
    this one, whose stamp follows in the next transaction."""
    conn = op.get_bind()
    if conn.dialect.name != "sqlite":
        return
    if on:
        bad = conn.exec_driver_sql("PRAGMA foreign_key_check").all()
        if bad:
            raise RuntimeError(f"foreign key violations after the migration: {bad[:10]}")
    conn.exec_driver_sql("COMMIT")
    conn.exec_driver_sql(f"PRAGMA foreign_keys={'ON' if on else 'OFF'}")
    conn.exec_driver_sql("BEGIN IMMEDIATE")


def upgrade() -> None:
    _sqlite_foreign_keys(False)
    _upgrade()  # on an error the transaction rolls back (and the engine is disposed)
    _sqlite_foreign_keys(True)


def _upgrade() -> None:
    for table in TABLES:
        with op.batch_alter_table(table, schema=None) as batch_op:
            batch_op.add_column(sa.Column("project_id", sa.Integer(), nullable=True))
    conn = op.get_bind()
    for stmt in BACKFILL:
        conn.execute(sa.text(stmt))
    orphans = sum(
        conn.execute(sa.text(f"SELECT COUNT(*) FROM {t} WHERE project_id IS NULL")).scalar_one()
        for t in TABLES
    )
    if orphans:
        projects = sa.table(
            "projects",
            sa.column("id", sa.Integer),
            sa.column("name", sa.String),
            sa.column("description", sa.Text),
            sa.column("created_at", sa.DateTime(timezone=True)),
        )
        pid = conn.execute(sa.select(projects.c.id).where(projects.c.name == UNASSIGNED)).scalar()
        if pid is None:
            conn.execute(
                projects.insert().values(
                    name=UNASSIGNED,
                    description="Jobs, models and evaluations from before they belonged to projects, "
                    "whose dataset snapshot no longer exists. Only admins see it.",
                    created_at=datetime.now(UTC),
                )
            )
            pid = conn.execute(sa.select(projects.c.id).where(projects.c.name == UNASSIGNED)).scalar_one()
        for t in TABLES:
            conn.execute(sa.text(f"UPDATE {t} SET project_id = :pid WHERE project_id IS NULL"), {"pid": pid})
    for table in TABLES:
        with op.batch_alter_table(table, schema=None) as batch_op:
            batch_op.alter_column("project_id", existing_type=sa.Integer(), nullable=False)
            batch_op.create_index(batch_op.f(f"ix_{table}_project_id"), ["project_id"], unique=False)
            batch_op.create_foreign_key(
                batch_op.f(f"fk_{table}_project_id_projects"),
                "projects",
                ["project_id"],
                ["id"],
                ondelete="CASCADE",
            )


def downgrade() -> None:
    _sqlite_foreign_keys(False)
    _downgrade()
    _sqlite_foreign_keys(True)


def _downgrade() -> None:
    for table in reversed(TABLES):
        with op.batch_alter_table(table, schema=None) as batch_op:
            batch_op.drop_constraint(batch_op.f(f"fk_{table}_project_id_projects"), type_="foreignkey")
            batch_op.drop_index(batch_op.f(f"ix_{table}_project_id"))
            batch_op.drop_column("project_id")
