"""The robot's errors outside its 37 geometric parameters, as smooth maps of the joint values.

A real MedRUE is not its geometric model (docs/MODEL.md, "Errors outside the geometric model"):
its carriage does not run on a straight line, q1 has a scale error and the revolute joints
have transmission errors that repeat with the angle. :class:`ErrorMaps` carries what the
reference sessions identified of them (:mod:`calib.identify.error_maps`), and the kinematics
apply it (:func:`calib.kinematics.forward`, :func:`calib.kinematics.inverse`):

- **the carriage**: it, and every point p it carries, is moved rigidly:
  ``p → p + t + ω × (p − [q1, 0, 0])`` in Φ_0, the rotation ω (small: tens of µrad) about the
  carriage's point on the guide's axis. Each of ``t = (t_x, t_y, t_z)`` and
  ``ω = (roll, pitch, yaw)`` is ``s(u) − s(u_home)``, s a Legendre series of
  ``u = (q1 − centre) / half`` (clipped to [−1, 1]: beyond the travel the map was identified
  over, it is held at its end). The degree-1 term of t_x is q1's scale error
  (κ = c_x1 / half), t_y, t_z are the straightness;
- **the joints** q2 … q5: the joint turns by ``q + e(q) − e(q_home)``,
  ``e(q) = Σ_h a_h sin(h q) + b_h cos(h q)``; ``span`` is the range its sweep covered (beyond
  it the harmonics are extrapolated: they repeat with the angle, holding an end value would
  put a kink where the robot has none).

Every map is zero at home, where the geometric parameters are measured, so a model without
maps and one with empty maps are the same robot.

Examples
--------
>>> maps = ErrorMaps(joints={"q2": JointMap(home=0.0, sin=(0.002,), cos=(0.0,))})
>>> q = np.array([[0.0, 90.0, 0.0, 0.0, 0.0, 0.0]])
>>> float(joint_errors(maps, q)[0, 1])
0.002
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.polynomial import legendre
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "CARRIAGE_TERMS",
    "MAP_JOINTS",
    "VERSION",
    "ErrorMaps",
    "GuideMap",
    "JointMap",
    "MapsError",
    "carriage_motion",
    "carriage_shift",
    "joint_errors",
    "maps_from_dict",
    "maps_to_dict",
]

Array = NDArray[np.float64]

#: the layout version of a model file's ``error_maps`` section
VERSION = 1
#: the revolute joints a sweep session can map (q6 is never swept)
MAP_JOINTS = ("q2", "q3", "q4", "q5")
#: the carriage map's six series, in :attr:`GuideMap.series` order (mm, mm, mm, deg, deg, deg)
CARRIAGE_TERMS = ("x", "y", "z", "roll", "pitch", "yaw")


class MapsError(ValueError):
    """A model file's ``error_maps`` section is not the documented layout."""


@dataclass(frozen=True)
class GuideMap:
    """The carriage's shift along the guide (module docstring).

    centre, half : q1 (mm) mapped to ``u = (q1 − centre) / half``.
    home : q1 at home (mm), where the map is zero.
    x, y, z : Legendre coefficients of t_x, t_y, t_z (mm), degree 0 first.
    roll, pitch, yaw : Legendre coefficients of the rotations about x_0, y_0, z_0 (deg).
    """

    centre: float = 0.0
    half: float = 300.0
    home: float = 0.0
    x: tuple[float, ...] = ()
    y: tuple[float, ...] = ()
    z: tuple[float, ...] = ()
    roll: tuple[float, ...] = ()
    pitch: tuple[float, ...] = ()
    yaw: tuple[float, ...] = ()

    @property
    def series(self) -> tuple[tuple[float, ...], ...]:
        """t_x, t_y, t_z, roll, pitch, yaw in that order (:data:`CARRIAGE_TERMS`)."""
        return (self.x, self.y, self.z, self.roll, self.pitch, self.yaw)

    @property
    def empty(self) -> bool:
        return not any(any(c[1:]) for c in self.series)


@dataclass(frozen=True)
class JointMap:
    """The transmission error of one revolute joint: ``sin[h−1]``, ``cos[h−1]`` (deg) of harmonic
    h, over the commanded ``span`` (deg) its sweep covered."""

    home: float = 0.0
    sin: tuple[float, ...] = ()
    cos: tuple[float, ...] = ()
    span: tuple[float, float] = (-180.0, 180.0)

    def __post_init__(self) -> None:
        if len(self.sin) != len(self.cos):
            raise MapsError(f"a joint map needs as many sin as cos terms, got {len(self.sin)} and {len(self.cos)}")

    @property
    def empty(self) -> bool:
        return not any(self.sin) and not any(self.cos)


@dataclass(frozen=True)
class ErrorMaps:
    """Every map of one robot; the default is none at all."""

    guide: GuideMap = GuideMap()
    joints: Mapping[str, JointMap] = field(default_factory=dict)

    def __post_init__(self) -> None:
        bad = [j for j in self.joints if j not in MAP_JOINTS]
        if bad:
            raise MapsError(f"joint maps: {bad[0]!r} is not one of {', '.join(MAP_JOINTS)}")
        object.__setattr__(self, "joints", MappingProxyType(dict(sorted(self.joints.items()))))

    def __hash__(self) -> int:
        return hash((self.guide, tuple(self.joints.items())))

    @property
    def empty(self) -> bool:
        return self.guide.empty and all(m.empty for m in self.joints.values())


def carriage_motion(maps: ErrorMaps, q1: ArrayLike) -> Array:
    """``(n, 6)``: the carriage's t (mm) and ω (rad) at commanded ``q1 : (n,)``, zero at home."""
    g = maps.guide
    q1 = np.asarray(q1, dtype=float)
    u = np.clip((q1 - g.centre) / g.half, -1.0, 1.0)
    u0 = np.clip((g.home - g.centre) / g.half, -1.0, 1.0)
    out = np.zeros((len(q1), 6))
    for a, coef in enumerate(g.series):
        if any(coef[1:]):
            out[:, a] = legendre.legval(u, coef) - legendre.legval(u0, coef)
    out[:, 3:] = np.radians(out[:, 3:])
    return out


def carriage_shift(maps: ErrorMaps, q1: ArrayLike, p_0: ArrayLike) -> Array:
    """``(n, 3)``: how far the carriage's maps move points ``p_0 : (n, 3)`` it carries at
    commanded ``q1 : (n,)`` (mm, Φ_0; module docstring)."""
    q1 = np.asarray(q1, dtype=float)
    m = carriage_motion(maps, q1)
    if not any(maps.guide.series[3:]):
        return m[:, :3]  # no rotation: the same shift for every point
    lever = np.array(p_0, dtype=float)
    lever[:, 0] -= q1
    return m[:, :3] + np.cross(m[:, 3:], lever)


def _cyclic(m: JointMap, q_deg: Array) -> Array:
    h = np.arange(1, len(m.sin) + 1)
    a = np.radians(q_deg)[..., None] * h
    return np.sin(a) @ np.asarray(m.sin) + np.cos(a) @ np.asarray(m.cos)


def joint_errors(maps: ErrorMaps, q: ArrayLike) -> Array:
    """``(n, 6)``: what the revolute joints turn beyond commanded ``q : (n, 6)`` (deg; column q1 is 0)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    out = np.zeros_like(q)
    for name, m in maps.joints.items():
        if m.sin:
            j = int(name[1:]) - 1
            out[:, j] = _cyclic(m, q[:, j]) - _cyclic(m, np.array([m.home]))[0]
    return out


def maps_to_dict(maps: ErrorMaps) -> dict[str, Any]:
    """The model file's ``error_maps`` section (docs/MODEL.md, "Error maps")."""
    g = maps.guide
    return {
        "version": VERSION,
        "guide": {
            "centre": g.centre,
            "half": g.half,
            "home": g.home,
            **{name: list(c) for name, c in zip(CARRIAGE_TERMS, g.series, strict=True)},
        },
        "joints": {
            j: {"home": m.home, "span": list(m.span), "sin": list(m.sin), "cos": list(m.cos)}
            for j, m in maps.joints.items()
        },
    }


def _numbers(value: Any, where: str) -> tuple[float, ...]:
    if not isinstance(value, list) or not all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) for v in value
    ):
        raise MapsError(f"{where} must be a list of finite numbers, got {value!r}")
    return tuple(float(v) for v in value)


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        raise MapsError(f"{where} must be a finite number, got {value!r}")
    return float(value)


def _keys(data: Any, keys: tuple[str, ...], where: str) -> None:
    if not isinstance(data, dict):
        raise MapsError(f"{where} must be a mapping, got {type(data).__name__}")
    missing = [k for k in keys if k not in data]
    unknown = [k for k in data if k not in keys]
    if missing or unknown:
        what = f"missing key '{where}.{missing[0]}'" if missing else f"unknown key '{where}.{unknown[0]}'"
        raise MapsError(what)


def maps_from_dict(data: Any) -> ErrorMaps:
    """Read a model file's ``error_maps`` section, refusing an unknown version or layout by name."""
    _keys(data, ("version", "guide", "joints"), "error_maps")
    if data["version"] != VERSION:
        raise MapsError(f"error_maps.version {data['version']!r}: this version reads layout {VERSION} only")
    g = data["guide"]
    _keys(g, ("centre", "half", "home", *CARRIAGE_TERMS), "error_maps.guide")
    half = _number(g["half"], "error_maps.guide.half")
    if half <= 0:
        raise MapsError(f"error_maps.guide.half must be positive, got {half!r}")
    guide = GuideMap(
        _number(g["centre"], "error_maps.guide.centre"),
        half,
        _number(g["home"], "error_maps.guide.home"),
        *(_numbers(g[a], f"error_maps.guide.{a}") for a in CARRIAGE_TERMS),
    )
    joints = {}
    if not isinstance(data["joints"], dict):
        raise MapsError(f"error_maps.joints must be a mapping, got {type(data['joints']).__name__}")
    for name, m in data["joints"].items():
        where = f"error_maps.joints.{name}"
        if name not in MAP_JOINTS:
            raise MapsError(f"{where}: not one of {', '.join(MAP_JOINTS)}")
        _keys(m, ("home", "span", "sin", "cos"), where)
        span = _numbers(m["span"], f"{where}.span")
        if len(span) != 2 or span[0] >= span[1]:
            raise MapsError(f"{where}.span must be [low, high] with low < high, got {list(span)}")
        joints[name] = JointMap(
            _number(m["home"], f"{where}.home"),
            _numbers(m["sin"], f"{where}.sin"),
            _numbers(m["cos"], f"{where}.cos"),
            (span[0], span[1]),
        )
    return ErrorMaps(guide, joints)
