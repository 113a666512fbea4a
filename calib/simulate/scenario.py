"""What the simulator needs to know about the true robot and the measurement set-up."""

from __future__ import annotations

import zlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from calib.model import Model
from calib.params import PARAMETERS
from calib.rotations import invert, rot_x, rot_y, rot_z, transform
from calib.simulate.nonideal import OutsideModel

Array = NDArray[np.float64]

#: The nest layout of docs/CAMPAIGN.md's example campaign.yaml.
DEFAULT_NESTS: dict[str, dict[str, list[str]]] = {
    "m1": {
        "L11": ["M1N1", "M1N2", "M1N3"],
        "L12": ["M1N4"],
        "L13": ["M1N5", "M1N6", "M1N7"],
        "L14": ["M1N8", "M1N9", "M1N10"],
    },
    "m2": {"L21": ["N1", "N2", "N3"], "L22": ["N4"], "L23": ["N5", "N6", "N7"], "L24": ["N8", "N9", "N10"]},
}
DEFAULT_TARGETS = {
    "world": ["PW1", "PW2", "PW3"],
    "plate": "PLATE*",
    "origin": "ORIGIN",
    "base": "SMR_BASE",
    "tool": "SMR_TOOL",
}
DEFAULT_ISO = {"centre": [15.0, -3.7, 106.6], "half_size": [150.0, 60.0, 40.0], "cycles": 30, "gamma": 180.0}


@dataclass(frozen=True)
class TrackerNoise:
    """Tracker noise in its spherical coordinates: σ = a + b·d (mm, d in mm).

    Defaults are half the MPE of a FARO ION-class tracker: range 4 μm + 0.2 μm/m, each
    transverse direction 5 μm + 1.25 μm/m.
    """

    range_a: float = 0.004
    range_b: float = 0.2e-6
    trans_a: float = 0.005
    trans_b: float = 1.25e-6

    def at(self, d: ArrayLike) -> tuple[Array, Array, Array]:
        """``(σ_range, σ_transverse, σ per coordinate)`` at distances ``d`` (mm) from the tracker.

        >>> [round(float(v), 5) for v in TrackerNoise().at(1000.0)]
        [0.0042, 0.00625, 0.00565]
        """
        d = np.asarray(d, dtype=float)
        s_r = self.range_a + self.range_b * d
        s_t = self.trans_a + self.trans_b * d
        return s_r, s_t, np.sqrt((s_r**2 + 2 * s_t**2) / 3.0)


@dataclass(frozen=True)
class NestSpec:
    """A nest on a link, in the link's local coordinates.

    ``s`` along the link from its proximal joint, ``t`` along Perp of that direction, ``dx``
    off the mechanism's mid-plane along x_0 (mm).
    """

    name: str
    mechanism: str
    link: str
    s: float
    t: float
    dx: float


@dataclass(frozen=True)
class Scenario:
    """A true robot, a tracker station and everything physical the campaign shoots.

    Attributes
    ----------
    truth : the true kinematic model; its ``b_q1`` is the true lost motion of the linear guide.
    seed : root of every random stream.
    T_L_W : (4, 4) world to tracker, ``p_L = T_L_W @ p_W``.
    world_nests : PW name -> (3,) SMR centre in Φ_W.
    plate_spots : (k, 3) SMR centres resting on the plate, Φ_0.
    origin_smr : (3,) SMR centre in the front centre hole, Φ_0.
    base_smr : (3,) SMR on the moving base at q1 = 0, Φ_0.
    nests : every link nest.
    outside : the true robot's errors outside its geometric model (guide straightness and
        rotations, q1 scale, cyclic joint errors; :mod:`calib.simulate.nonideal`), or None.
    """

    truth: Model
    seed: int
    T_L_W: Array
    world_nests: Mapping[str, Array]
    plate_spots: Array
    origin_smr: Array
    base_smr: Array
    nests: tuple[NestSpec, ...]
    smr_diameter: float = 38.1
    noise: TrackerNoise = field(default_factory=TrackerNoise)
    encoder_std: float = 1e-4  # deg, per pose (servo jitter and quantisation)
    q1_std: float = 1e-3  # mm, per pose
    #: shoot the world nests twice each at the start and at the end of every session but
    #: world/nests (rows with an empty pose); False gives an old-format campaign
    reference_shots: bool = True
    #: set the tracker up at a new station (metres, tens of degrees away) for every session
    #: but world/nests, as a campaign over several days does
    restation: bool = False
    #: session key -> (translation mm, rotation deg): the tracker bumped halfway through it
    bumps: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    layout: Mapping[str, Mapping[str, list[str]]] = field(default_factory=lambda: DEFAULT_NESTS)
    targets: Mapping[str, object] = field(default_factory=lambda: DEFAULT_TARGETS)
    iso: Mapping[str, object] = field(default_factory=lambda: DEFAULT_ISO)
    #: None: the true robot is its geometric model (and the output is what it was before)
    outside: OutsideModel | None = None
    #: the half-sizes (mm, Φ_W) of the box the tool sessions' SMR targets fill about the ISO
    #: centre; None: the reference design's (calib.plan.programs.TOOL_HALF_BOX)
    tool_half_box: tuple[float, float, float] | None = None

    def rng(self, key: str) -> np.random.Generator:
        """An independent stream per session key, so adding a session changes no other."""
        return np.random.default_rng([self.seed, zlib.crc32(key.encode())])

    def station(self, key: str) -> Array:
        """(4, 4) world to tracker for session ``key``: :attr:`T_L_W`, or a station of its own."""
        if not self.restation or key == "world/nests":
            return self.T_L_W
        centre = np.asarray(self.iso["centre"], dtype=np.float64)
        return _tracker_pose(self.rng(f"{key}#station"), centre)

    def bump(self, key: str) -> Array:
        """(4, 4) the tracker's move halfway through session ``key``, in its own frame (identity if none)."""
        if key not in self.bumps:
            return np.eye(4)
        mm, deg = self.bumps[key]
        rng = self.rng(f"{key}#bump")
        t = rng.normal(size=3)
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = np.radians(deg)
        K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        R = np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K
        return transform(R, mm * t / np.linalg.norm(t))


def _tracker_pose(rng: np.random.Generator, centre_W: Array) -> Array:
    distance = rng.uniform(2000.0, 4000.0)
    azimuth = rng.uniform(0.0, 2 * np.pi)
    position = centre_W + np.array([distance * np.cos(azimuth), distance * np.sin(azimuth), rng.uniform(100, 400)])
    yaw = rng.uniform(0.0, 2 * np.pi)
    tilt = np.radians(rng.normal(0.0, 0.3, size=2))
    R_W_L = rot_z(yaw) @ rot_x(tilt[0]) @ rot_y(tilt[1])
    return invert(transform(R_W_L, position))


def _nests(rng: np.random.Generator, layout: Mapping[str, Mapping[str, list[str]]]) -> tuple[NestSpec, ...]:
    """Nests per docs/CAMPAIGN.md: two near the ends of a link, the third well off their line."""
    lengths = {"1": 400.0, "2": 520.0, "3": 400.0, "4": 520.0}
    specs = []
    for mech, links in layout.items():
        outward = -1.0 if mech == "m1" else 1.0
        names = [n for link in links.values() for n in link]
        offsets = rng.permutation(np.linspace(15.0, 60.0, len(names)))
        off = dict(zip(names, offsets))
        for link, nest_names in links.items():
            L = lengths[link[-1]]
            slots = [(0.1, 0.0), (0.9, 0.0), (0.5, 90.0)] if len(nest_names) > 1 else [(0.5, -30.0)]
            for name, (frac, t) in zip(nest_names, slots):
                s = L * frac + rng.uniform(-10.0, 10.0)
                specs.append(NestSpec(name, mech, link, s, t + rng.uniform(-5.0, 5.0), outward * off[name]))
    return tuple(specs)


def make_scenario(truth: Model, seed: int, **overrides: object) -> Scenario:
    """The reference campaign set-up for ``truth``, drawn from ``seed``.

    The tracker stands 2–4 m from the ISO box at an arbitrary yaw and a small tilt.
    """
    rng = np.random.default_rng([seed, 0])
    iso = cast(Mapping[str, Any], overrides.get("iso", DEFAULT_ISO))
    layout = cast(Mapping[str, Mapping[str, list[str]]], overrides.get("layout", DEFAULT_NESTS))
    T_L_W = _tracker_pose(rng, np.asarray(iso["centre"], dtype=np.float64))
    smr_r = float(cast(float, overrides.get("smr_diameter", 38.1))) / 2
    world_nests = {
        "PW3": np.zeros(3),
        "PW1": np.array([rng.uniform(700, 900), 0.0, 0.0]),
        "PW2": np.array([rng.uniform(200, 400), rng.uniform(500, 700), 0.0]),
    }
    k = int(rng.integers(12, 21))
    plate = np.column_stack([rng.uniform(-350, 600, k), rng.uniform(-450, -20, k), np.full(k, smr_r)])
    hole = 12.0  # mm diameter of the front centre hole
    origin = np.array([0.0, 0.0, np.sqrt(smr_r**2 - (hole / 2) ** 2)])
    base = np.array([-150.0, -250.0, 60.0]) + rng.uniform(-20, 20, 3)
    kwargs: dict[str, Any] = dict(overrides)
    return Scenario(
        truth=truth,
        seed=seed,
        T_L_W=T_L_W,
        world_nests=world_nests,
        plate_spots=plate,
        origin_smr=origin,
        base_smr=base,
        nests=_nests(rng, layout),
        **kwargs,
    )


#: what :func:`noise_free` switches off: the tracker, the encoders and the guide's jitter
NOISE_FREE: dict[str, object] = {"noise": TrackerNoise(0.0, 0.0, 0.0, 0.0), "encoder_std": 0.0, "q1_std": 0.0}


def noise_free(truth: Model, seed: int, **overrides: object) -> Scenario:
    """:func:`make_scenario` without any noise: shots are exact, joints reach ``with_backlash(q)``.

    The backlash stays (it is the truth's ``b_q1``, a model parameter, not noise); the random
    streams are drawn as in a noisy scenario of the same seed, with zero spread.
    """
    return make_scenario(truth, seed, **{**NOISE_FREE, **overrides})


#: Paper Table 4, identified column: the reference true robot for groups 1–4.
PAPER_IDENTIFIED = {
    "l_10": 151.580,
    "l_11": 400.510,
    "l_12": 518.605,
    "l_13": 400.656,
    "l_14": 523.003,
    "l_20": 151.007,
    "l_21": 400.401,
    "l_22": 523.075,
    "l_23": 400.926,
    "l_24": 526.285,
    "y_O1": -153.714,
    "z_O1": 305.442,
    "y_O2": -156.169,
    "z_O2": 309.001,
    "theta_1": 148.906,
    "theta_2": 150.583,
    "dq2": 1.445,
    "dq3": -0.730,
    "dq4": 1.521,
    "dq5": -0.093,
    "x_W": -115.587,
    "y_W": -140.868,
    "z_W": 27.452,
    "gamma_W": 0.292,
    "beta_W": -0.057,
    "alpha_W": 0.286,
}


#: range of the true lost motion of the linear guide drawn by :func:`random_truth` (mm)
BACKLASH_RANGE = (0.02, 0.12)


def random_truth(
    nominal: Model, rng: np.random.Generator, tool_scale: float = 0.3, backlash: tuple[float, float] = BACKLASH_RANGE
) -> Model:
    """A random true robot with deviations from ``nominal`` as large as the paper's.

    Groups 1–4 deviate like paper Table 4 (identified − nominal: up to ~6 mm, ~1.5°);
    the tool group by a few tenths (``tool_scale`` mm or deg); dq1 stays 0 (docs/MODEL.md).
    The guide's lost motion b_q1 (group 6) is drawn uniformly in ``backlash`` (mm, ≥ 0),
    whatever the nominal's. Draws follow the parameter table's order, b_q1 last.
    """
    spread = {1: (6.0, 0.3), 2: (None, 1.5), 3: (5.0, 1.5), 4: (4.0, None), 5: (tool_scale, tool_scale)}
    lo, hi = backlash
    if not 0.0 <= lo <= hi:
        raise ValueError(f"backlash range must satisfy 0 <= low <= high, got {backlash}")
    updates = {}
    for spec in PARAMETERS:
        if spec.name == "dq1":
            continue
        if spec.group == 6:
            updates[spec.name] = rng.uniform(lo, hi)
            continue
        mm, deg = spread[spec.group]
        scale = mm if spec.unit == "mm" else deg
        if scale is not None:
            updates[spec.name] = nominal[spec.name] + rng.uniform(-scale, scale)
    return nominal.replace(**updates)
