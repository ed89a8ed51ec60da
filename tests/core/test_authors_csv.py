"""The paper authors' labeled drive logs: parsing, blemishes, and their real labels."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from backseat.authors_csv import AuthorsCsvError, drive_kind, pair_passes, read_authors_csv
from backseat.feedback import compute_feedback, disagreement, feedback_summary

REPO = Path(__file__).resolve().parents[2]
AUTHORS = REPO.parent / "shared" / "data" / "reneg-authors"


def row(i, theta, c, x=None):
    x = float(i) if x is None else x
    return (
        f"C:\\Users\\b\\drive\\IMG\\center(theta={round(theta * 50)})_2018_03_21_19_00_"
        f"{i // 10:02d}_{(i % 10) * 69:03d}.jpg,null,null,{theta},{c},1,0,15.2,"
        f"{x},1.68,{x * 0.5},0.999,-0.016,0.038,0.0017"
    )


def test_parses_bom_empty_rows_and_bogus_last_row(tmp_path):
    lines = [row(i, 0.1 * (i % 3 - 1), (i % 4 - 2) * 4.0) for i in range(12)]
    lines.append(row(12, 0.0, 0.0, x=-300.0))  # pose jumps back: bogus
    p = tmp_path / "swerve_left.csv"
    p.write_text("\ufeff" + "\n".join(lines) + "\n,,,,\n,,,,", encoding="utf-8")
    d = read_authors_csv(p)
    assert len(d) == 12
    assert [why.split(":")[0] for _, why in d.dropped] == ["bogus last row", "empty row", "empty row"]
    assert d.dropped[0][0] == 13
    np.testing.assert_allclose(d.t[:3], [0.0, 0.069, 0.138], atol=1e-6)
    assert d.correction_deg[0] == -8.0 and d.theta[0] == pytest.approx(-0.1)
    drive = d.to_drive()
    assert len(drive) == 12 and drive.pose.shape == (12, 3)
    assert drive.meta["name"] == "swerve_left"


@pytest.mark.parametrize(
    ("bad", "msg"),
    [
        (lambda r: r.replace(",15.2,", ",fast,"), "line 2, field 'speed': 'fast' is not a number"),
        (lambda r: r + ",extra", "line 2: 16 fields, expected 15"),
        (lambda r: r.replace("_2018_03_21_19_00_", "_"), "line 2, field 'center'"),
        (lambda r: r.replace(",null,null,0.0,", ",null,null,2.5,"), "line 2, field 'theta': 2.5"),
    ],
)
def test_malformed_rows_name_line_and_field(tmp_path, bad, msg):
    lines = [row(0, 0.1, 0.0), bad(row(1, 0.0, 0.0)), row(2, 0.1, 0.0)]
    p = tmp_path / "x.csv"
    p.write_text("\n".join(lines))
    with pytest.raises(AuthorsCsvError, match=msg.replace("(", r"\(")):
        read_authors_csv(p)


def test_drive_kind():
    assert drive_kind("no_eps_lanechange_left.csv") == "lane_change_left"
    assert drive_kind("swerve_right.csv") == "swerve_right"


PAIRS = [
    ("swerve_left", "no_eps_swerve_left"),
    ("swerve_right", "no_eps_swerve_right"),
    ("lane_change_left", "no_eps_lanechange_left"),
    ("lane_change_right", "no_eps_lanechange_right"),
]


@pytest.mark.shared_data
def test_real_authors_labels(capsys, shared_data):
    # shared_data skips on a fresh clone and fails under CI=true when the data is missing.
    report = {}
    for first, second in PAIRS:
        a = read_authors_csv(AUTHORS / f"{first}.csv")
        b = read_authors_csv(AUTHORS / f"{second}.csv")
        assert len(a) > 8000
        assert np.all(np.diff(a.t) > 0)
        fb = np.asarray(compute_feedback(a.theta, a.correction_deg))
        opposite = (np.sign(a.correction_deg) == -np.sign(a.theta)) & (np.abs(a.correction_deg) > 5)
        same = (np.sign(a.correction_deg) == np.sign(a.theta)) & (a.theta != 0)
        assert opposite.sum() > 100 and np.all(fb[opposite] < 0)
        assert same.sum() > 100 and np.all(fb[same] >= 0)
        assert np.all(fb[a.correction_deg == 0] == 1.0)
        s = feedback_summary(fb)
        assert 0.05 < s["negative"] < 0.4  # mostly fine driving with deliberate bad stretches
        ia, ib = pair_passes(a, b)
        assert len(ia) >= 0.99 * len(a)
        assert np.mean(a.theta[ia] == b.theta[ib]) > 0.97
        agree = disagreement(np.stack([a.correction_deg[ia], b.correction_deg[ib]]), theta=a.theta[ia])
        assert 0.2 < agree["pearson_r_outside_eps"] < 0.8  # moderate, as the README says
        assert agree["feedback_sign_agreement"] > 0.8
        report[drive_kind(first)] = (
            round(s["positive"], 3),
            round(s["negative"], 3),
            round(agree["pearson_r_outside_eps"], 2),
        )
    with capsys.disabled():
        print("\nauthors' labels (positive share, negative share, r between passes):", report)
