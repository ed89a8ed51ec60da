"""The OpenCV bar chart writes a labeled PNG and survives NaN / empty error bars."""

from __future__ import annotations

import math
from pathlib import Path

import cv2

from bench.charts import bar_chart, nice_ticks


def test_bar_chart_png(tmp_path: Path) -> None:
    p = bar_chart(
        tmp_path / "c.png",
        title="t",
        ylabel="time lasted (s)",
        labels=["a", "b long label", "c"],
        values=[10.0, 20.0, math.nan],
        err_lo=[8.0, 15.0, math.nan],
        err_hi=[12.0, 30.0, math.nan],
        points=[[9.0, 11.0], [15.0, 30.0], []],
        hlines=[(25.0, "cap")],
    )
    img = cv2.imread(str(p))
    assert img is not None and img.shape == (540, 900, 3)
    assert (img < 250).any()


def test_nice_ticks() -> None:
    assert nice_ticks(113.4)[-1] >= 113.4
    assert nice_ticks(0.0) == [0.0, 1.0]
