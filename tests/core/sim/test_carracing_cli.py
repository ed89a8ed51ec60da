"""The ``backseat sim`` commands (the CarRacing adapter is tested in ``test_carracing.py``)."""

from __future__ import annotations

import numpy as np
from typer.testing import CliRunner


def test_cli_record_label_render_evaluate(tmp_path):
    from backseat.commands.sim import app
    from backseat.drive import Drive

    runner = CliRunner()
    out = tmp_path / "drive"
    r = runner.invoke(
        app,
        [
            "record",
            str(out),
            "--driver",
            "lane_change",
            "--side",
            "right",
            "--minutes",
            "0.05",
            "--annotators",
            "2",
        ],
    )
    assert r.exit_code == 0, r.output
    d = Drive.load(out)
    assert len(d) == 60 and d.frames is not None
    assert sorted(p.name for p in (out / "labels").iterdir()) == ["synthetic-0.csv", "synthetic-1.csv"]
    r = runner.invoke(app, ["render", str(tmp_path / "p.png"), "--topdown"])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "p.png").exists() and (tmp_path / "p-topdown.png").exists()
    r = runner.invoke(
        app, ["evaluate", "--trials", "2", "--seconds", "5", "--json", str(tmp_path / "e.json")]
    )
    assert r.exit_code == 0, r.output
    assert "time lasted 5.0" in r.output
    r = runner.invoke(app, ["record", str(tmp_path / "x"), "--driver", "nope"])
    assert r.exit_code != 0
    assert np.isfinite(d.theta).all()
