"""Named tracks of the built-in simulator: each name has one builder, ``seed -> Track``.

The difficulty presets (``backseat.sim.track.PRESETS``) build a procedural track per seed;
fixed tracks such as ``reneg-unity`` ignore the seed. Adding a track is one module with its
builder and one :func:`register_track` call below; the environment, the labeler and
everything that names a track read this registry."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from backseat.sim.reneg_unity import TRACK_NAME as RENEG_UNITY
from backseat.sim.reneg_unity import reneg_unity_track
from backseat.sim.track import PRESETS, Track, generate_track


@dataclass(frozen=True)
class NamedTrack:
    name: str
    build: Callable[[int], Track]
    seeded: bool
    """True when every seed gives another track (the presets); False for a fixed track."""
    description: str


_TRACKS: dict[str, NamedTrack] = {}


def register_track(name: str, build: Callable[[int], Track], *, seeded: bool, description: str) -> None:
    if name in _TRACKS:
        raise ValueError(f"track {name!r} is registered twice")
    _TRACKS[name] = NamedTrack(name, build, seeded, description)


def track_names() -> tuple[str, ...]:
    """Every track name, presets first, in registration order."""
    return tuple(_TRACKS)


def get_track(name: str) -> NamedTrack:
    try:
        return _TRACKS[name]
    except KeyError:
        raise ValueError(f"track {name!r} is not one of {', '.join(_TRACKS)}") from None


def build_track(name: str, seed: int) -> Track:
    """The track called ``name`` (for a preset, the one drawn from ``seed``)."""
    return get_track(name).build(seed)


def _preset(difficulty: str) -> Callable[[int], Track]:
    return lambda seed: generate_track(seed, difficulty)


for _name, _difficulty in PRESETS.items():
    register_track(
        _name,
        _preset(_name),
        seeded=True,
        description=f"procedural, {_name} difficulty (corner radius ratio {_difficulty.corner_radius_ratio})",
    )
# Rebuilt from the authors' logged poses, which must be present (they are not shipped).
register_track(
    RENEG_UNITY,
    lambda _seed: reneg_unity_track(),
    seeded=False,
    description="the paper authors' Unity track, rebuilt from their logged poses",
)
