"""Bar charts with error bars drawn with OpenCV (matplotlib is not installed here).

``bar_chart`` draws one bar per label with an asymmetric error bar (the paper's figures
show mean with min-max over training runs), optional per-run dots and dashed reference
lines, a labeled y axis with a grid, and writes a PNG.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

PALETTE = [
    (214, 39, 40),
    (31, 119, 180),
    (44, 160, 44),
    (255, 127, 14),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
]
"""RGB, tab10."""
FONT = cv2.FONT_HERSHEY_SIMPLEX


def bgr(rgb: tuple[int, int, int]) -> tuple[int, int, int]:
    """An RGB colour (``PALETTE``) in OpenCV's channel order."""
    return (rgb[2], rgb[1], rgb[0])


def nice_ticks(vmax: float, n: int = 6) -> list[float]:
    """Round tick values from 0 to at least ``vmax``."""
    if not math.isfinite(vmax) or vmax <= 0:
        return [0.0, 1.0]
    raw = vmax / n
    mag = 10 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw)
    return [i * step for i in range(int(math.ceil(vmax / step)) + 1)]


def text(
    img: np.ndarray,
    s: str,
    org: tuple[int, int],
    scale: float = 0.45,
    colour: tuple[int, int, int] = (30, 30, 30),
    thick: int = 1,
    anchor: str = "left",
) -> None:
    """Draw ``s`` at ``org`` (its vertical middle), anchored left, center or right."""
    (w, h), _ = cv2.getTextSize(s, FONT, scale, thick)
    x, y = org
    if anchor == "center":
        x -= w // 2
    elif anchor == "right":
        x -= w
    cv2.putText(img, s, (x, y + h // 2), FONT, scale, colour, thick, cv2.LINE_AA)


def _wrap(label: str, width: int = 14) -> list[str]:
    words, lines, cur = label.split(), [], ""
    for w in words:
        if cur and len(cur) + 1 + len(w) > width:
            lines.append(cur)
            cur = w
        else:
            cur = f"{cur} {w}".strip()
    return [*lines, cur] if cur else lines


def bar_chart(
    path: str | Path,
    *,
    title: str,
    ylabel: str,
    labels: Sequence[str],
    values: Sequence[float],
    err_lo: Sequence[float] | None = None,
    err_hi: Sequence[float] | None = None,
    points: Sequence[Sequence[float]] | None = None,
    hlines: Sequence[tuple[float, str]] = (),
    note: str = "",
    width: int = 900,
    height: int = 540,
) -> Path:
    """Write a PNG bar chart. ``err_lo`` / ``err_hi`` are the absolute ends of each error bar
    (e.g. min and max over training seeds); ``points`` are per-bar dots (e.g. each seed)."""
    n = len(labels)
    vals = np.asarray(values, dtype=np.float64)
    lo = np.asarray(err_lo if err_lo is not None else vals, dtype=np.float64)
    hi = np.asarray(err_hi if err_hi is not None else vals, dtype=np.float64)
    pts = [np.asarray(p, dtype=np.float64) for p in points] if points is not None else []
    finite = [
        v for v in [*vals, *hi, *[x for p in pts for x in p], *[h for h, _ in hlines]] if math.isfinite(v)
    ]
    ticks = nice_ticks(max(finite) * 1.05 if finite else 1.0)
    ymax = ticks[-1]
    img = np.full((height, width, 3), 255, np.uint8)
    # reference lines are named in the right margin, where no bar's value label can cover them
    label_w = max((cv2.getTextSize(name, FONT, 0.4, 1)[0][0] for _, name in hlines), default=0)
    left, right, top, bottom = 80, 30 + label_w, 60, 110
    pw, ph = width - left - right, height - top - bottom

    def ypx(v: float) -> int:
        return int(round(top + ph * (1 - max(0.0, min(v, ymax)) / ymax)))

    text(img, title, (width // 2, 22), 0.6, thick=2, anchor="center")
    if note:
        text(img, note, (width // 2, 44), 0.42, (90, 90, 90), anchor="center")
    for tv in ticks:
        y = ypx(tv)
        cv2.line(img, (left, y), (left + pw, y), (225, 225, 225), 1)
        text(img, f"{tv:g}", (left - 8, y), 0.42, anchor="right")
    cv2.line(img, (left, top), (left, top + ph), (60, 60, 60), 1)
    cv2.line(img, (left, top + ph), (left + pw, top + ph), (60, 60, 60), 1)
    # y label, rotated
    (tw, th), _ = cv2.getTextSize(ylabel, FONT, 0.5, 1)
    flat = np.full((th + 10, tw + 4, 3), 255, np.uint8)
    cv2.putText(flat, ylabel, (2, th + 3), FONT, 0.5, (30, 30, 30), 1, cv2.LINE_AA)
    lab = cv2.rotate(flat, cv2.ROTATE_90_COUNTERCLOCKWISE)
    y0 = max(0, top + ph // 2 - lab.shape[0] // 2)
    img[y0 : y0 + lab.shape[0], 8 : 8 + lab.shape[1]] = lab[: height - y0]
    slot = pw / max(n, 1)
    bw = int(min(90, slot * 0.6))
    for i in range(n):
        cx = int(left + slot * (i + 0.5))
        colour = bgr(PALETTE[i % len(PALETTE)])
        if math.isfinite(vals[i]):
            cv2.rectangle(img, (cx - bw // 2, ypx(vals[i])), (cx + bw // 2, top + ph), colour, -1)
            top_v = max(vals[i], hi[i]) if math.isfinite(hi[i]) else vals[i]
            text(img, f"{vals[i]:.1f}", (cx, ypx(top_v) - 12), 0.42, anchor="center")
        if math.isfinite(lo[i]) and math.isfinite(hi[i]) and hi[i] > lo[i]:
            cv2.line(img, (cx, ypx(lo[i])), (cx, ypx(hi[i])), (20, 20, 20), 2)
            for v in (lo[i], hi[i]):
                cv2.line(img, (cx - 8, ypx(v)), (cx + 8, ypx(v)), (20, 20, 20), 2)
        if i < len(pts):
            for k, v in enumerate(pts[i]):
                if math.isfinite(v):
                    cv2.circle(img, (cx + 14 + 6 * (k % 3), ypx(v)), 4, (255, 255, 255), -1)
                    cv2.circle(img, (cx + 14 + 6 * (k % 3), ypx(v)), 4, (20, 20, 20), 1)
        for k, line in enumerate(_wrap(labels[i])[:3]):
            text(img, line, (cx, top + ph + 16 + 16 * k), 0.42, anchor="center")
    for hv, name in hlines:
        if not math.isfinite(hv):
            continue
        y = ypx(hv)
        for x in range(left, left + pw, 14):
            cv2.line(img, (x, y), (min(x + 7, left + pw), y), (90, 90, 90), 1)
        text(img, name, (left + pw + 6, y), 0.4, (90, 90, 90))
    legend = "bar: mean over training seeds; whisker: min-max over seeds; dots: each seed"
    text(img, legend, (width // 2, height - 14), 0.4, (90, 90, 90), anchor="center")
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(out), img):
        raise OSError(f"{out}: could not write the PNG")
    return out
