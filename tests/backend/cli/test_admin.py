"""``backseat setup``, ``admin`` and ``db`` as a user runs them (the real CLI in a subprocess,
on a temporary data directory): the admin password is printed once and works."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

from sqlalchemy import create_engine, select
from sqlalchemy.orm import Session

from backend.core.security import verify_password
from backend.models import User
from tests.conftest import ROOT


def _cli(data: Path, *args: str) -> subprocess.CompletedProcess[str]:
    env = {
        **os.environ,
        "BACKSEAT_ENV": "test",
        "BACKSEAT_DATA_DIR": str(data),
        "BACKSEAT_DATABASE_URL": f"sqlite:///{data / 'db.sqlite'}",
        "BACKSEAT_STORAGE_URL": str(data / "storage"),
    }
    return subprocess.run(
        [sys.executable, "-m", "backseat.cli", *args],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


def _password_works(data: Path, username: str, password: str) -> bool:
    engine = create_engine(f"sqlite:///{data / 'db.sqlite'}")
    with Session(engine) as db:
        user = db.scalar(select(User).where(User.username == username))
        ok = user is not None and verify_password(user.password_hash, password)
    engine.dispose()
    return ok


def test_setup_prints_the_admin_password_once_and_reset_sets_a_new_one(tmp_path):
    first = _cli(tmp_path, "setup", "--no-demo")
    assert first.returncode == 0, first.stderr
    # one line, the only one: the console stays quiet
    (line,) = first.stdout.strip().splitlines()
    password = re.fullmatch(r"Admin account created: user 'admin', password: (\S+)  \(shown once; .*\)", line)
    assert password, line
    assert _password_works(tmp_path, "admin", password[1])

    again = _cli(tmp_path, "setup", "--no-demo")
    assert again.returncode == 0 and again.stdout == "", again.stdout  # never printed twice

    reset = _cli(tmp_path, "admin", "reset-password")
    new = re.fullmatch(r"new password for 'admin': (\S+)\n", reset.stdout)
    assert new and new[1] != password[1]
    assert _password_works(tmp_path, "admin", new[1]) and not _password_works(tmp_path, "admin", password[1])


def test_create_user_refuses_an_unknown_role_and_a_duplicate(tmp_path):
    assert _cli(tmp_path, "db", "upgrade").returncode == 0
    made = _cli(tmp_path, "admin", "create-user", "ann", "--password", "correct horse")
    assert made.returncode == 0 and made.stdout == "created annotator 'ann'\n"
    assert _password_works(tmp_path, "ann", "correct horse")
    bad = _cli(tmp_path, "admin", "create-user", "bob", "--role", "emperor")
    assert bad.returncode == 2 and "--role must be one of admin, annotator, viewer" in bad.stderr
    dup = _cli(tmp_path, "admin", "create-user", "ann")
    assert dup.returncode == 1 and dup.stderr.startswith("error: ")
