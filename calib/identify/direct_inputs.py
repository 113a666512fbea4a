"""Groups 1–4 as the end-effector fit's inputs (their values and joint covariance), and the
tool shots' forward kinematics with the backlash law."""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from calib.backlash import backlash_lag
from calib.identify.joints import JointPoints
from calib.identify.parameters import mechanism_functions
from calib.identify.propagate import jacobian
from calib.identify.stations import Station, perturb
from calib.identify.tool_names import DIRECT_NAMES
from calib.identify.tool_shots import ToolShots
from calib.identify.world import VECTOR, WORLD_PARAMS, WorldFrame
from calib.kinematics import smr_positions
from calib.model import Model
from calib.rotations import apply

__all__ = ["DirectInputs", "direct_inputs", "predict_0"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class DirectInputs:
    """Groups 1–4 as the direct method left them, as one flat input vector with covariance.

    ``u`` stacks the world vector (:data:`calib.identify.world.VECTOR`, 12), each
    mechanism's joint points (10 each, sorted by mechanism) and the registration error of
    each re-stationed tool session (6 each, :func:`calib.identify.stations.perturb`, zero at
    the estimate). Its covariance keeps what the stages share: the joint points of both
    mechanisms depend on the world frame.
    """

    world: WorldFrame
    joints: Mapping[str, JointPoints]
    nominal: Model
    u: Array
    cov: Array
    stations: Mapping[str, Station] = dataclasses.field(default_factory=dict)

    def split(self, u: Array) -> tuple[Array, dict[str, Array]]:
        w = u[: len(VECTOR)]
        yz = {m: u[len(VECTOR) + 10 * k : len(VECTOR) + 10 * (k + 1)] for k, m in enumerate(sorted(self.joints))}
        return w, yz

    def registration(self, u: Array) -> dict[str, Array]:
        start = len(VECTOR) + 10 * len(self.joints)
        return {key: u[start + 6 * k : start + 6 * (k + 1)] for k, key in enumerate(self.stations)}

    @functools.cached_property
    def _functions(self) -> dict[str, list]:
        return {m: mechanism_functions(jp, self.nominal) for m, jp in self.joints.items()}

    def model(self, u: Array | None = None) -> Model:
        """The nominal model with groups 1–4 from ``u`` (default: the direct values)."""
        w, yz = self.split(self.u if u is None else u)
        values = dict(zip(WORLD_PARAMS, map(float, w[:6])))
        for m, functions in self._functions.items():
            points = yz[m].reshape(5, 2)
            for names, h in functions:
                values.update(zip(names, map(float, h(points))))
        return self.nominal.replace(**values)

    def T_0_L(self, u: Array | None = None) -> Array:
        return self.world.T_0_L(self.split(self.u if u is None else u)[0])

    def measured_0(self, shots: ToolShots, u: Array | None = None) -> Array:
        """(n, 3) the shots in Φ_0, for the world frame and the registrations in ``u``."""
        u = self.u if u is None else u
        p = shots.p_L
        if self.stations:
            p = p.copy()
            for key, delta in self.registration(u).items():
                rows = shots.session == key
                p[rows] = perturb(self.stations[key], p[rows], delta)[0]
        return apply(self.T_0_L(u), p)

    def direct_values(self) -> dict[str, float]:
        """Groups 1–4 as the direct method gave them."""
        model = self.model()
        return {n: model[n] for n in DIRECT_NAMES}

    def direct_cov(self) -> Array:
        """``(26, 26)`` their joint covariance over :data:`DIRECT_NAMES`, from that of ``u``."""

        def values(b: Sequence[Array]) -> Array:
            model = self.model(b[0])
            return np.array([model[n] for n in DIRECT_NAMES])

        G = jacobian(values, [self.u], 0, 1e-6)
        return np.asarray(G @ self.cov @ G.T, dtype=np.float64)

    def direct_std(self) -> dict[str, float]:
        """Their standard uncertainties, from the joint covariance of ``u``."""
        return dict(zip(DIRECT_NAMES, np.sqrt(np.diag(self.direct_cov()))))


def direct_inputs(
    world: WorldFrame, joints: Mapping[str, JointPoints], nominal: Model, stations: Mapping[str, Station] | None = None
) -> DirectInputs:
    """Stack the world vector, the joint points and the tool sessions' registrations with
    their joint covariance (``stations``: session key -> station; only re-stationed ones count)."""
    mechs = sorted(joints)
    moved = {k: st for k, st in sorted((stations or {}).items()) if st.registered}
    u = np.concatenate([world.vector, *(joints[m].yz.ravel() for m in mechs), np.zeros(6 * len(moved))])
    n_w = len(VECTOR)
    C = np.zeros((len(u), len(u)))
    C[:n_w, :n_w] = world.cov
    for a, ma in enumerate(mechs):
        sa = slice(n_w + 10 * a, n_w + 10 * (a + 1))
        Ja = joints[ma].d_world
        C[sa, :n_w] = Ja @ world.cov
        C[:n_w, sa] = C[sa, :n_w].T
        for b, mb in enumerate(mechs):
            sb = slice(n_w + 10 * b, n_w + 10 * (b + 1))
            C[sa, sb] = joints[ma].cov if a == b else Ja @ world.cov @ joints[mb].d_world.T
    start = n_w + 10 * len(mechs)
    for k, st in enumerate(moved.values()):
        C[start + 6 * k : start + 6 * (k + 1), start + 6 * k : start + 6 * (k + 1)] = st.cov
    return DirectInputs(world, dict(joints), nominal, u, C, moved)


# --------------------------------------------------------------------------------------
# The fit
# --------------------------------------------------------------------------------------


def predict_0(model: Model, shots: ToolShots) -> Array:
    """(n, 3) the tool SMR in Φ_0 by forward kinematics with the backlash law."""
    q = shots.q.copy()
    q[:, 0] += backlash_lag(model["b_q1"], shots.s)
    return smr_positions(model, q, labels=shots.labels)
