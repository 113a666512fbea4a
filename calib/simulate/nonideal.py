"""Errors of the true robot outside its 37-parameter geometric model.

A real MedRUE is not its model: its guide is not straight, its carriage rocks as it travels,
the q1 drive has a scale error and the revolute joints have cyclic transmission errors. The
simulator's true robot carries them on top of the geometric truth and the guide's backlash
(:class:`OutsideModel`, ``Scenario.outside``; docs/METHOD.md, "Errors outside the geometric
model in the simulator"). They are smooth functions of the joint values and the same in every
session.

**The carriage** (the U-shaped base carrying both five-bars). Each of its five errors, the
straightness δy, δz (mm, along y_0, z_0) and the rotations roll, pitch, yaw (deg, about x_0,
y_0, z_0), is a :class:`Profile` of the carriage's position x along the guide, u = x / L with
L = :data:`GUIDE_HALF_TRAVEL` (300 mm, the guide session's ±300 mm)::

    f(x) = bow·u² + s_curve·P3(u) + wave·[sin(ωu + φ) − sin φ − m·u]
    P3(u) = (5u³ − 3u)/2,   ω = 2π L / wavelength,   m = 3 cos φ (sin ω − ω cos ω) / ω²

a bow, an S-shape and a waviness; each term is zero at x = 0 and has no least-squares trend
over |x| ≤ L (m is the sine's trend). So at home (q1 = 0) the carriage is where the geometric
truth puts it (the sweeps and link sessions, at home less the backlash lag, see under 0.1 μm
of it), and the guide's least-squares line over its travel is parallel to x_0, as Φ_0
defines it. The displacement is rigid, a rotation R = Rx(roll) Ry(pitch) Rz(yaw) about the
**pivot** [x, 0, 0] (the carriage's point that is O_0 at home: on the guide's axis, at plate
height), then the pivot moved by [0, δy, δz]::

    p_0 = [x, δy, δz] + R (p_c − [x, 0, 0])

for every point p_c the carriage carries, as the geometric model puts it (the joint points,
the wrist, the tool SMR, the link nests, the guide session's SMR). x = q1 + q̃1 is where the
carriage really is: the commanded q1 with the backlash lag, the scale error and the jitter.

**The scale error** κ of q1: the carriage travels q1·(1 + κ) (the lagged q1, about q1 = 0).

**The revolute joints** q2 … q6: a transmission error once and twice per turn of the joint's
true angle θ = q + q̃ (commanded plus the model's offset, before the error itself)::

    e_j(θ) = Σ_{h=1,2} a_jh · sin(h·θ + φ_jh)        (deg)

The joint reaches q + e_j(θ). Unlike the guide's, e_j is not zero at home: there it acts as
an offset, which the direct method takes into dq_j.

:func:`random_outside_model` draws the ranges below (``scale`` = 1: a "realistic" robot; 2
doubles every error); peaks are over |x| ≤ L.

=====================  =====================================================
straightness δy, δz    peak |f| uniform in 10–30 μm each
roll, pitch, yaw       peak |f| uniform in 10–40 μrad each
scale κ                uniform in ±30 ppm
cyclic a_jh            uniform in 0.001–0.003° per harmonic, φ_jh in 0–360°
=====================  =====================================================
"""

from __future__ import annotations

import zlib
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import ArrayLike, NDArray

from calib.artifact import write_text
from calib.kinematics import Kinematics
from calib.model import Model, parse_yaml
from calib.rotations import apply, rot_x, rot_y, rot_z, transform

Array = NDArray[np.float64]

#: L of the guide's profiles: half the guide session's travel around home (mm)
GUIDE_HALF_TRAVEL = 300.0
#: the carriage's errors, in :class:`OutsideModel`'s field order (mm, mm, deg, deg, deg)
CARRIAGE = ("y", "z", "roll", "pitch", "yaw")
#: the revolute joints with a cyclic error, columns 1 … 5 of q
REVOLUTE = ("q2", "q3", "q4", "q5", "q6")
#: harmonics of the cyclic errors (per turn)
HARMONICS = (1, 2)
#: realistic ranges (scale 1) of :func:`random_outside_model`
STRAIGHTNESS_RANGE = (0.010, 0.030)  # mm, peak
ROTATION_RANGE = (float(np.degrees(10e-6)), float(np.degrees(40e-6)))  # deg, peak
SCALE_RANGE = 30e-6  # ±, of q1
CYCLIC_RANGE = (0.001, 0.003)  # deg, per harmonic
#: the command line's levels of errors outside the model: their ``scale``, None for none
LEVELS: Mapping[str, float | None] = {"none": None, "realistic": 1.0, "double": 2.0}
#: where a profile's peak is taken: 0.1 mm steps over ±L, within ~1e-6 of the true peak
_PEAK_POINTS = 6001


@dataclass(frozen=True)
class Profile:
    """One smooth error of the carriage along the guide (module docstring's f(x)).

    ``bow``, ``s_curve``, ``wave`` in the profile's unit (mm for straightness, deg for a
    rotation); ``wavelength`` in mm; ``phase`` φ in deg.
    """

    bow: float = 0.0
    s_curve: float = 0.0
    wave: float = 0.0
    wavelength: float = 400.0
    phase: float = 0.0


@dataclass(frozen=True)
class Cyclic:
    """The cyclic transmission error of one revolute joint: amplitudes a_h and phases φ_h (deg),
    one per harmonic of :data:`HARMONICS`."""

    amplitude: tuple[float, float] = (0.0, 0.0)
    phase: tuple[float, float] = (0.0, 0.0)


@dataclass(frozen=True)
class OutsideModel:
    """Every error of the true robot outside its geometric model (module docstring).

    Attributes
    ----------
    y, z : straightness of the carriage's pivot along y_0, z_0 (mm).
    roll, pitch, yaw : the carriage's rotations about x_0, y_0, z_0 (deg).
    q1_scale : κ, the carriage travels q1·(1 + κ).
    joints : the cyclic errors of q2 … q6, in that order.
    half_travel : L of the profiles (mm).
    """

    y: Profile = Profile()
    z: Profile = Profile()
    roll: Profile = Profile()
    pitch: Profile = Profile()
    yaw: Profile = Profile()
    q1_scale: float = 0.0
    joints: tuple[Cyclic, ...] = (Cyclic(),) * len(REVOLUTE)
    half_travel: float = GUIDE_HALF_TRAVEL

    def __post_init__(self) -> None:
        if len(self.joints) != len(REVOLUTE):
            raise ValueError(f"joints: one cyclic error per joint {', '.join(REVOLUTE)}, got {len(self.joints)}")

    @classmethod
    def none(cls) -> OutsideModel:
        """No error at all: the true robot is its geometric model."""
        return cls()

    def profiles(self, x: ArrayLike) -> Array:
        """The carriage's five errors at positions ``x : (n,)`` (mm): (n, 5), :data:`CARRIAGE` order."""
        return np.stack([profile(getattr(self, name), x, self.half_travel) for name in CARRIAGE], axis=-1)


def profile(p: Profile, x: ArrayLike, half_travel: float = GUIDE_HALF_TRAVEL) -> Array:
    """The module docstring's f(x) for positions ``x : (n,)`` (mm): (n,), in ``p``'s unit."""
    u = np.asarray(x, dtype=float) / half_travel
    omega = 2.0 * np.pi * half_travel / p.wavelength
    phi = np.radians(p.phase)
    trend = 3.0 * np.cos(phi) * (np.sin(omega) - omega * np.cos(omega)) / omega**2
    wave = np.sin(omega * u + phi) - np.sin(phi) - trend * u
    return p.bow * u**2 + p.s_curve * 0.5 * (5.0 * u**3 - 3.0 * u) + p.wave * wave


def peak(p: Profile, half_travel: float = GUIDE_HALF_TRAVEL) -> float:
    """max |f(x)| over |x| ≤ ``half_travel`` (on a 0.1 mm grid for L = 300 mm)."""
    x = np.linspace(-half_travel, half_travel, _PEAK_POINTS)
    return float(np.abs(profile(p, x, half_travel)).max())


def cyclic_error(c: Cyclic, theta: ArrayLike) -> Array:
    """e(θ) = Σ_h a_h sin(h θ + φ_h) (deg) for true joint angles ``theta : (n,)`` (deg)."""
    t = np.radians(np.asarray(theta, dtype=float))
    e = np.zeros_like(t)
    for h, a, phi in zip(HARMONICS, c.amplitude, c.phase):
        e += a * np.sin(h * t + np.radians(phi))
    return e


def reached_joints(outside: OutsideModel, model: Model, q: ArrayLike) -> Array:
    """Joints ``q : (n, 6)`` (q1 already lagged by the backlash) as the robot reaches them.

    q1 is scaled by 1 + κ; q2 … q6 get their cyclic error at their true angle (``q`` plus
    ``model``'s offsets dq2 … dq6). Returns a new (n, 6) array.
    """
    q = np.array(np.atleast_2d(q), dtype=float)
    q[:, 0] *= 1.0 + outside.q1_scale
    for col, (joint, c) in enumerate(zip(REVOLUTE, outside.joints), start=1):
        q[:, col] += cyclic_error(c, q[:, col] + model[f"d{joint}"])
    return q


def carriage_transform(outside: OutsideModel, x: ArrayLike) -> Array:
    """The carriage's rigid displacement at positions ``x : (n,)`` (mm, q1 + q̃1 reached).

    Returns
    -------
    T_0_c : (n, 4, 4) with ``p_0 = T_0_c p_c``: ``p_c`` where the geometric model puts a
        point the carriage carries, ``p_0`` where it is (both in Φ_0). Exactly the identity
        for :meth:`OutsideModel.none`.
    """
    x = np.atleast_1d(np.asarray(x, dtype=float))
    f = outside.profiles(x)
    gamma, beta, alpha = np.radians(f[:, 2:]).T
    R = rot_x(gamma) @ rot_y(beta) @ rot_z(alpha)
    zero = np.zeros_like(x)
    pivot_c = np.stack([x, zero, zero], axis=-1)
    pivot_0 = np.stack([x, f[:, 0], f[:, 1]], axis=-1)
    return transform(R, pivot_0 - np.einsum("nij,nj->ni", R, pivot_c))


def carry(T_0_c: Array, p_c: ArrayLike) -> Array:
    """Points the carriage carries, ``p_c : (n, 3)`` or ``(n, k, 3)``, moved by ``T_0_c : (n, 4, 4)``."""
    p = np.asarray(p_c, dtype=float)
    T = T_0_c.reshape(T_0_c.shape[:1] + (1,) * (p.ndim - 2) + (4, 4))
    return apply(T, p)


def carried_kinematics(kin_c: Kinematics, T_0_c: Array) -> Kinematics:
    """``kin_c`` (the geometric model's points, (n, …)) with every point and the wrist moved by ``T_0_c``."""
    return Kinematics(
        {name: carry(T_0_c, p) for name, p in kin_c.points.items()},
        T_0_c[:, :3, :3] @ kin_c.R_0w,
        carry(T_0_c, kin_c.p_w),
        carry(T_0_c, kin_c.p_S),
        kin_c.q_DE1,
    )


def _random_profile(rng: np.random.Generator, size: float, half_travel: float) -> Profile:
    """A bow-dominated shape with some S and waviness, scaled to peak ``size``."""
    bow_sign, wave_sign = (1.0 if rng.random() < 0.5 else -1.0 for _ in range(2))
    shape = Profile(
        bow=bow_sign * rng.uniform(0.5, 1.0),
        s_curve=rng.uniform(-0.5, 0.5),
        wave=wave_sign * rng.uniform(0.2, 0.5),
        wavelength=rng.uniform(150.0, 400.0),
        phase=rng.uniform(0.0, 360.0),
    )
    k = size / peak(shape, half_travel)
    return replace(shape, bow=shape.bow * k, s_curve=shape.s_curve * k, wave=shape.wave * k)


def random_outside_model(
    rng: np.random.Generator, scale: float = 1.0, half_travel: float = GUIDE_HALF_TRAVEL
) -> OutsideModel:
    """A true robot's errors outside the model, in the module docstring's ranges times ``scale``.

    ``scale`` multiplies every size and nothing else: the same ``rng`` state gives the same
    shapes and phases, so ``scale=2`` is exactly twice ``scale=1`` (0 gives no error). Draws,
    in order: y, z, roll, pitch, yaw (sign of bow, sign of wave, size, shape), κ, then per joint
    q2 … q6 its amplitudes and phases.
    """
    if not (np.isfinite(scale) and scale >= 0.0):
        raise ValueError(f"scale must be a finite number >= 0, got {scale}")
    guide = {}
    for name in CARRIAGE:
        lo, hi = STRAIGHTNESS_RANGE if name in ("y", "z") else ROTATION_RANGE
        size = scale * rng.uniform(lo, hi)
        guide[name] = _random_profile(rng, size, half_travel)
    kappa = scale * rng.uniform(-SCALE_RANGE, SCALE_RANGE)
    joints = []
    for _ in REVOLUTE:
        a1, a2 = scale * rng.uniform(*CYCLIC_RANGE, size=len(HARMONICS))
        phi1, phi2 = rng.uniform(0.0, 360.0, size=len(HARMONICS))
        joints.append(Cyclic((float(a1), float(a2)), (float(phi1), float(phi2))))
    return OutsideModel(**guide, q1_scale=float(kappa), joints=tuple(joints), half_travel=half_travel)


def outside_rng(seed: int) -> np.random.Generator:
    """The stream the command line draws a robot's errors outside the model from (its own, per seed)."""
    return np.random.default_rng([seed, zlib.crc32(b"outside")])


def outside_for_level(level: str, seed: int) -> OutsideModel | None:
    """The errors of :data:`LEVELS` ``level`` for ``seed`` (None for ``"none"``)."""
    if level not in LEVELS:
        raise ValueError(f"errors outside the model {level!r}: expected one of {', '.join(LEVELS)}")
    scale = LEVELS[level]
    return None if scale is None else random_outside_model(outside_rng(seed), scale)


def to_dict(outside: OutsideModel) -> dict[str, Any]:
    """The truth file's layout: ``guide: {y: {...}, …}``, ``joints: {q2: {...}, …}``, plain floats."""
    return {
        "units": {"length": "mm", "angle": "deg"},
        "half_travel": float(outside.half_travel),
        "q1_scale": float(outside.q1_scale),
        "guide": {name: {k: float(v) for k, v in asdict(getattr(outside, name)).items()} for name in CARRIAGE},
        "joints": {
            joint: {"amplitude": [float(v) for v in c.amplitude], "phase": [float(v) for v in c.phase]}
            for joint, c in zip(REVOLUTE, outside.joints)
        },
    }


def _keys(data: Any, expected: set[str], where: str) -> Mapping[str, Any]:
    if not isinstance(data, Mapping) or set(data) != expected:
        got = sorted(data) if isinstance(data, Mapping) else type(data).__name__
        raise ValueError(f"{where}: expected keys {sorted(expected)}, got {got}")
    return data


def from_dict(data: Any, source: str = "outside model") -> OutsideModel:
    """Inverse of :func:`to_dict`; a missing or unknown key is an error naming it."""
    top = _keys(data, {"units", "half_travel", "q1_scale", "guide", "joints"}, source)
    if dict(top["units"]) != {"length": "mm", "angle": "deg"}:
        raise ValueError(f"{source}: units must be {{length: mm, angle: deg}}, got {top['units']}")
    names = {f.name for f in fields(Profile)}
    guide = _keys(top["guide"], set(CARRIAGE), f"{source}: guide")
    profiles = {}
    for name in CARRIAGE:
        terms = _keys(guide[name], names, f"{source}: guide.{name}")
        profiles[name] = Profile(**{k: float(v) for k, v in terms.items()})
    per_joint = _keys(top["joints"], set(REVOLUTE), f"{source}: joints")
    joints = []
    for joint in REVOLUTE:
        c = _keys(per_joint[joint], {"amplitude", "phase"}, f"{source}: joints.{joint}")
        if len(c["amplitude"]) != len(HARMONICS) or len(c["phase"]) != len(HARMONICS):
            raise ValueError(f"{source}: joints.{joint}: one amplitude and one phase per harmonic {HARMONICS}")
        (a1, a2), (phi1, phi2) = c["amplitude"], c["phase"]
        joints.append(Cyclic((float(a1), float(a2)), (float(phi1), float(phi2))))
    return OutsideModel(
        **profiles, q1_scale=float(top["q1_scale"]), joints=tuple(joints), half_travel=float(top["half_travel"])
    )


def save_outside_model(outside: OutsideModel, path: str | Path, header: str = "") -> None:
    """Write ``outside`` as a YAML truth file (full float precision), atomically."""
    lines = "".join(f"# {line}\n" for line in header.splitlines())
    write_text(lines + yaml.safe_dump(to_dict(outside), sort_keys=False), path)


def load_outside_model(path: str | Path) -> OutsideModel:
    """Read a file of :func:`save_outside_model`."""
    return from_dict(parse_yaml(Path(path).read_text(encoding="utf-8"), "outside-model truth file"), str(path))
