"""``reneg-unity``: the paper authors' Unity track, rebuilt from the poses they logged, and a
replay of their drives in the built-in simulator.

The authors' label files (``../shared/data/reneg-authors``, see its README) log the car's
Unity position and rotation at ~15 Hz but no images. Their road's centreline is not
published either, so it is estimated from the drives themselves: the swerve and
lane-change drives were driven on the left and on the right of the road, so per stretch
of road the middle is halfway between the mean left-side path and the mean right-side path.
The half-width is the farthest any drive went from that middle plus half the car's width
and a margin (the drives never left the road).

Coordinates: Unity is left-handed with y up; seen from above, (x, z) is a proper
right-handed plane, so the track uses (x, z) as (x, y) in metres. A Unity heading ψ about
the up axis (0 = facing +z, clockwise from above) is the simulator's yaw π/2 − ψ.
Speeds in the logs are mph (15.2 ≈ 6.8 m/s, the distance the poses move per second).

:func:`replay_frames` renders the front-camera frame at each logged pose, which gives the
telemetry-only drives images a policy network can be trained on. The environment on this
track is ``LaneFollowEnv(track="reneg-unity")`` (named in ``backseat.sim.tracks``).
"""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from backseat.authors_csv import AuthorsDrive, read_authors_csv
from backseat.drive import Drive
from backseat.sim.track import Track, resample_closed

if TYPE_CHECKING:  # the environment builds this track through backseat.sim.tracks: no import cycle
    from backseat.sim.env import LaneFollowEnv

TRACK_NAME = "reneg-unity"
MPH = 0.44704
"""Metres per second per mph (the logs' speed unit)."""
UNITY_SPEED_MPS = 15.2 * MPH
"""The authors drove at 15.2 mph; reneg-unity episodes use that speed."""
DRIVE_FILES = ("swerve_left", "swerve_right", "lane_change_left", "lane_change_right")
"""The four distinct drives (the ``no_eps_*`` files repeat their poses)."""
CAR_HALF_WIDTH_M = 0.8
EDGE_MARGIN_M = 0.5


def default_data_dir() -> Path:
    """``<repo>/../shared/data/reneg-authors`` (never copied into the project)."""
    return Path(__file__).resolve().parents[3] / "shared" / "data" / "reneg-authors"


def unity_yaw(drive: AuthorsDrive) -> np.ndarray:
    """The simulator's yaw (radians, CCW from +x in the (x, z) plane) of each logged frame."""
    yaw: np.ndarray = math.pi / 2 - drive.yaw
    return yaw


def to_sim_drive(drive: AuthorsDrive, name: str | None = None) -> Drive:
    """A telemetry-only :class:`Drive` in simulator conventions (pose x, z, sim yaw; m/s)."""
    keep = np.concatenate([[True], np.diff(drive.t) > 0]) if len(drive.t) else np.zeros(0, bool)
    yaw = np.angle(np.exp(1j * unity_yaw(drive)))
    pose = np.stack([drive.position[:, 0], drive.position[:, 2], yaw], axis=1)
    return Drive(
        theta=drive.theta[keep],
        t=drive.t[keep],
        speed=drive.speed[keep] * MPH,
        pose=pose[keep],
        theta_max_deg=drive.theta_max_deg,
        meta={
            "name": name or Path(drive.path).stem,
            "source": "authors_csv",
            "track": TRACK_NAME,
            "track_seed": 0,
        },
    )


def _circular_smooth(v: np.ndarray, sigma: float) -> np.ndarray:
    n = len(v)
    k = np.arange(-int(3 * sigma), int(3 * sigma) + 1)
    w = np.exp(-0.5 * (k / sigma) ** 2)
    w /= w.sum()
    idx = (np.arange(n)[:, None] + k[None, :]) % n
    return np.tensordot(v[idx], w, axes=([1], [0])) if v.ndim == 1 else np.einsum("nkd,k->nd", v[idx], w)


def _first_lap(xy: np.ndarray, min_len_m: float = 300.0, close_m: float = 5.0) -> np.ndarray:
    step = np.hypot(*np.diff(xy, axis=0).T)
    travelled = np.concatenate([[0.0], np.cumsum(step)])
    d0 = np.hypot(*(xy - xy[0]).T)
    cand = np.flatnonzero((travelled > min_len_m) & (d0 < close_m))
    if not len(cand):
        raise ValueError("no closed lap found in the logged poses")
    return xy[: int(cand[0])]


def estimate_centreline(
    drives: dict[str, np.ndarray], *, iterations: int = 3, spacing_m: float = 2.0, bin_m: float = 4.0
) -> tuple[np.ndarray, float]:
    """(centreline (M, 2), half-width) from logged (N, 2) paths keyed by drive name; names
    ending in ``left`` / ``right`` say which side of the road they were driven on."""
    first = next(iter(drives.values()))
    ref = resample_closed(_circular_smooth(_first_lap(first), 5.0), spacing_m)
    for _ in range(iterations):
        track = Track(ref, half_width=10.0, name="estimate")
        nb = max(8, int(track.length // bin_m))
        side_mean: dict[str, np.ndarray] = {}
        for side in ("left", "right"):
            tot = np.zeros(nb)
            cnt = np.zeros(nb)
            for name, xy in drives.items():
                if not name.endswith(side):
                    continue
                for chunk in np.array_split(xy, max(1, len(xy) // 2000)):
                    p = track.project(chunk)
                    b = np.minimum((p.s / track.length * nb).astype(int), nb - 1)
                    np.add.at(tot, b, p.lateral)
                    np.add.at(cnt, b, 1)
            side_mean[side] = np.where(cnt > 0, tot / np.maximum(cnt, 1), np.nan)
        mid = 0.5 * (side_mean["left"] + side_mean["right"])
        mid = np.where(np.isfinite(mid), mid, 0.0)
        mid = _circular_smooth(mid, 2.0)
        b_of_vertex = np.minimum((track.s / track.length * nb).astype(int), nb - 1)
        shift = mid[b_of_vertex]
        normal = np.stack([track.tangent[:, 1], -track.tangent[:, 0]], axis=1)  # right of travel
        ref = resample_closed(_circular_smooth(ref + normal * shift[:, None], 3.0), spacing_m)
    track = Track(ref, half_width=10.0, name="estimate")
    all_xy = np.concatenate(list(drives.values()))
    lat = np.concatenate(
        [np.abs(track.project(c).lateral) for c in np.array_split(all_xy, max(1, len(all_xy) // 2000))]
    )
    half_width = float(np.percentile(lat, 99.9)) + CAR_HALF_WIDTH_M + EDGE_MARGIN_M
    return resample_closed(ref, 0.5), half_width


@lru_cache(maxsize=2)
def load_authors_drives(data_dir: str | None = None) -> dict[str, AuthorsDrive]:
    """The four distinct drives (plus the ``no_eps_*`` second labeling passes when present),
    by file stem. Raises FileNotFoundError naming the folder when the data is missing."""
    folder = Path(data_dir) if data_dir is not None else default_data_dir()
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: the authors' labels are not here")
    out = {}
    for path in sorted(folder.glob("*.csv")):
        out[path.stem] = read_authors_csv(path)
    missing = [n for n in DRIVE_FILES if n not in out]
    if missing:
        raise FileNotFoundError(f"{folder}: missing {', '.join(m + '.csv' for m in missing)}")
    return out


@lru_cache(maxsize=2)
def reneg_unity_track(data_dir: str | None = None) -> Track:
    """The authors' Unity track rebuilt from their logged poses (deterministic for the data)."""
    drives = load_authors_drives(data_dir)
    paths = {
        n: np.stack([drives[n].position[:, 0], drives[n].position[:, 2]], axis=1).astype(np.float64)
        for n in DRIVE_FILES
    }
    # the authors drove the lap one way round; keep the centreline in their direction
    centre, half_width = estimate_centreline(paths)
    track = Track(
        centre,
        half_width=half_width,
        name=TRACK_NAME,
        seed=0,
        meta={"source": "authors' logged poses", "half_width_m": half_width},
    )
    first = paths[DRIVE_FILES[0]]
    p = track.project(first[:50])
    if track.ds(float(p.s[0]), float(p.s[-1])) < 0:
        track = Track(centre[::-1].copy(), half_width=half_width, name=TRACK_NAME, seed=0, meta=track.meta)
    return track


def replay_frames(env: LaneFollowEnv, drive: Drive, idx: np.ndarray | None = None) -> np.ndarray:
    """(K, H, W, 3) uint8 front-camera frames at the drive's logged poses (rows ``idx``)."""
    env.reset(seed=0)
    rows = np.arange(len(drive)) if idx is None else np.asarray(idx)
    out = np.empty((len(rows), env.camera_params.height, env.camera_params.width, 3), np.uint8)
    for k, i in enumerate(rows):
        x, y, yaw = (float(v) for v in drive.pose[i])
        out[k] = env.render_pose(x, y, yaw)
    return out
