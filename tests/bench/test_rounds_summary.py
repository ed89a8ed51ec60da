"""bench/rounds_summary.py pools rounds runs over training seeds: trials of every seed
together, at-cap counts per seed, and each arm against the first on the same test tracks.
It refuses runs it cannot pool (unfinished, another mode, a seed twice)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from bench.rounds_summary import load_runs, merge_runs, pool, versus, write


def _run(
    folder: Path,
    seed: int,
    times: dict[str, list[float]],
    *,
    cap: float = 120.0,
    val_loss: float = 0.2,
    **mode: object,
) -> Path:
    models = {}
    for name, ts in times.items():
        arm, _, k = name.rpartition("-r")
        trials = [{"time_lasted_s": t, "reason": "time_limit" if t >= cap else "off_road"} for t in ts]
        models[name] = {
            "arm": arm,
            "round": int(k),
            "minutes": 2.0 + int(k),
            "test": {"trials": trials},
            "train": {"val_loss": val_loss},
        }
    config = {
        "seed": seed,
        "rounds": 1,
        "trials": 2,
        "cap_s": cap,
        "arms": ["feedback", "feedback-prompt"],
        **mode,
    }
    doc = {"mode": "weak-start-labelers", "mode_config": config, "complete": True, "models": models}
    folder.mkdir(parents=True)
    (folder / "results.json").write_text(json.dumps(doc))
    return folder


def test_pools_seeds_and_pairs_arms_on_the_same_tracks(tmp_path: Path) -> None:
    r0 = [100.0, 120.0]
    a = _run(
        tmp_path / "a",
        0,
        {
            "feedback-r0": r0,
            "feedback-r1": [20.0, 120.0],
            "feedback-prompt-r0": r0,
            "feedback-prompt-r1": [120.0, 120.0],
        },
    )
    b = _run(
        tmp_path / "b",
        1,
        {
            "feedback-r0": r0,
            "feedback-r1": [60.0, 80.0],
            "feedback-prompt-r0": r0,
            "feedback-prompt-r1": [60.0, 120.0],
        },
    )
    pooled = pool(load_runs([a, b]))
    fb, pr = pooled["models"]["feedback-r1"], pooled["models"]["feedback-prompt-r1"]
    assert fb["trials"] == 4 and fb["at_cap"] == 1 and fb["at_cap_per_seed"] == [1, 0]
    assert pr["at_cap"] == 3 and pr["at_cap_per_seed"] == [2, 1]
    assert fb["time_mean"] == pytest.approx(70.0)
    # seed 0: prompt +50 s a trial on average, seed 1: +20 s
    vs = pr["vs_feedback"]
    assert vs["mean_diff_s"] == pytest.approx(35.0)
    assert 20.0 <= vs["ci95_lo"] <= vs["mean_diff_s"] <= vs["ci95_hi"] <= 50.0
    write(tmp_path / "out", [a, b], pooled)
    summary = (tmp_path / "out" / "summary.md").read_text()
    assert "3/4 (75%)" in summary and "+35.0" in summary
    assert (tmp_path / "out" / "rounds.png").stat().st_size > 1000


def test_refuses_runs_it_cannot_pool(tmp_path: Path) -> None:
    times = {
        "feedback-r0": [1.0, 2.0],
        "feedback-r1": [1.0, 2.0],
        "feedback-prompt-r0": [1.0, 2.0],
        "feedback-prompt-r1": [1.0, 2.0],
    }
    a = _run(tmp_path / "a", 0, times)
    same_seed = _run(tmp_path / "b", 0, times)
    other_mode = _run(tmp_path / "c", 1, times, cap=60.0)
    with pytest.raises(SystemExit, match="same training seed"):
        load_runs([a, same_seed])
    with pytest.raises(SystemExit, match="another mode"):
        load_runs([a, other_mode])
    doc = json.loads((a / "results.json").read_text())
    (a / "results.json").write_text(json.dumps({**doc, "complete": False}))
    with pytest.raises(SystemExit, match="not complete"):
        load_runs([a])


def _live(folder: Path, seed: int, times: dict[str, list[float]], **mode: object) -> Path:
    """A --weak-start-live run (possibly unfinished) beside the runs ``_run`` writes."""
    path = _run(folder, seed, times, arms=["live-human-like"], **mode)  # type: ignore[arg-type]
    doc = json.loads((path / "results.json").read_text())
    (path / "results.json").write_text(json.dumps({**doc, "mode": "weak-start-live", "complete": False}))
    return path


def test_with_adds_another_modes_arms_to_the_runs_of_their_seeds(tmp_path: Path) -> None:
    r0 = [100.0, 120.0]
    base = {
        "feedback-r0": r0,
        "feedback-r1": [20.0, 120.0],
        "feedback-prompt-r0": r0,
        "feedback-prompt-r1": r0,
    }
    a = _run(tmp_path / "a", 0, base)
    b = _run(tmp_path / "b", 1, {**base, "feedback-r1": [60.0, 80.0]})
    # seed 0's live run finished round 1, seed 1's only model 0 (still running)
    la = _live(
        tmp_path / "la",
        0,
        {"feedback-r0": r0, "live-human-like-r0": r0, "live-human-like-r1": [120.0, 120.0]},
    )
    # seed 1's model 0 retrained on another CPU: the same trials, the last bits of its loss differ
    lb = _live(tmp_path / "lb", 1, {"feedback-r0": r0, "live-human-like-r0": r0}, val_loss=0.25)
    runs = load_runs([a, b])
    checked = merge_runs(runs, [la, lb])
    assert checked == [
        "feedback-r0 (seed 0, validation loss the same)",
        "feedback-r0 (seed 1, validation loss 0.25 vs 0.2)",
    ]
    pooled = pool(runs)
    assert pooled["arms"] == ["feedback", "feedback-prompt", "live-human-like"]
    live1 = pooled["models"]["live-human-like-r1"]
    assert live1["seeds"] == [0] and live1["at_cap"] == 2
    rows = versus(pooled, ["live-human-like"])
    vs_fb = next(r for r in rows if r["other"] == "feedback" and r["round"] == 1)
    # paired on seed 0 only: +100 s on the first track, 0 on the second; +50% of trials at the cap
    assert vs_fb["seeds"] == [0] and vs_fb["mean_diff_s"] == pytest.approx(50.0)
    assert vs_fb["at_cap_diff"] == pytest.approx(0.5)
    write(tmp_path / "out", [a, b], {**pooled, "checked": checked}, [la, lb], ["live-human-like"])
    summary = (tmp_path / "out" / "summary.md").read_text()
    assert "## Paired differences" in summary and "+50.0" in summary and "HACO" in summary


def test_with_refuses_runs_that_do_not_pair(tmp_path: Path) -> None:
    times = {"feedback-r0": [1.0, 2.0], "feedback-r1": [1.0, 2.0], "feedback-prompt-r0": [1.0, 2.0]}
    a = _run(tmp_path / "a", 0, {**times, "feedback-prompt-r1": [1.0, 2.0]})
    other_model0 = _live(tmp_path / "l0", 0, {"feedback-r0": [1.0, 3.0]})
    other_seed = _live(tmp_path / "l1", 7, {"feedback-r0": [1.0, 2.0]})
    other_sizes = _live(tmp_path / "l2", 0, {"feedback-r0": [1.0, 2.0]}, cap=60.0)
    with pytest.raises(SystemExit, match="not the seed-0 run's model"):
        merge_runs(load_runs([a]), [other_model0])
    with pytest.raises(SystemExit, match="no run of training seed 7"):
        merge_runs(load_runs([a]), [other_seed])
    with pytest.raises(SystemExit, match="other sizes"):
        merge_runs(load_runs([a]), [other_sizes])
