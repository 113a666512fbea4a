"""Forward and inverse kinematics of MedRUE (MODEL.md), batched over poses.

Conventions: q : (n, 6) joint values (q1 mm, q2 … q6 deg) as commanded; the model's
offsets are added inside. Points are in Φ_0 unless a name ends in ``_W``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from calib.model import Model
from calib.rotations import euler_xyz_to_matrix, rot_x, rot_y, rot_z

MECHANISMS = ("m1", "m2")
JOINT_POINTS = ("A", "B", "C", "D", "E", "F")
#: proximal joint columns (qa, qc) of each mechanism in q : (n, 6)
PROXIMAL = {"m1": (1, 2), "m2": (3, 4)}

Array = NDArray[np.float64]


class UnreachableError(ValueError):
    """A target or joint vector outside the robot's working mode."""


@dataclass(frozen=True)
class Kinematics:
    """Every point of MODEL.md for n poses, in Φ_0.

    Attributes
    ----------
    points : ``"A1"`` … ``"F2"`` -> (n, 3).
    R_0w : (n, 3, 3) wrist orientation ``Rx(γ) Ry(β) Rz(α)``.
    p_w : (n, 3) wrist origin.
    p_S : (n, 3) SMR centre on the probe.
    q_DE1 : (n,) angle of link L14 (deg).
    """

    points: dict[str, Array]
    R_0w: Array
    p_w: Array
    p_S: Array
    q_DE1: Array

    def in_world(self, model: Model) -> Kinematics:
        """The same poses with every point and the wrist orientation in Φ_W.

        (``R_0w`` then holds R_Ww = R_W0 R_0w.)
        """
        R_W0, o_W0 = world_transform(model)
        move = lambda p: p @ R_W0.T + o_W0  # noqa: E731
        return Kinematics(
            {k: move(p) for k, p in self.points.items()}, R_W0 @ self.R_0w, move(self.p_w), move(self.p_S), self.q_DE1
        )


def world_transform(model: Model) -> tuple[Array, Array]:
    """``(R_W0 (3, 3), o_W0 (3,))`` with ``p_W = R_W0 @ p_0 + o_W0``."""
    v = model.values
    R_W0 = euler_xyz_to_matrix(v["gamma_W"], v["beta_W"], v["alpha_W"])
    return R_W0, np.array([v["x_W"], v["y_W"], v["z_W"]])


def to_world(model: Model, p_0: ArrayLike) -> Array:
    """Points ``(..., 3)`` from Φ_0 to Φ_W."""
    R_W0, o_W0 = world_transform(model)
    return np.asarray(p_0, dtype=float) @ R_W0.T + o_W0


def to_base(model: Model, p_W: ArrayLike) -> Array:
    """Points ``(..., 3)`` from Φ_W to Φ_0."""
    R_W0, o_W0 = world_transform(model)
    return (np.asarray(p_W, dtype=float) - o_W0) @ R_W0


def psi(phi_deg: ArrayLike) -> Array:
    """Ψ(φ) = [0, −sin φ, cos φ], ``(...,)`` -> ``(..., 3)``."""
    phi = np.radians(np.asarray(phi_deg, dtype=float))
    return np.stack([np.zeros_like(phi), -np.sin(phi), np.cos(phi)], axis=-1)


def perp(u: ArrayLike) -> Array:
    """+90° about x_0 for vectors of the y_0 z_0 plane: [0, u_y, u_z] -> [0, −u_z, u_y]."""
    u = np.asarray(u, dtype=float)
    return np.stack([np.zeros(u.shape[:-1]), -u[..., 2], u[..., 1]], axis=-1)


def angle_of(v: ArrayLike) -> Array:
    """φ (deg) with Ψ(φ) ∥ v for vectors ``(..., 3)`` of the y_0 z_0 plane."""
    v = np.asarray(v, dtype=float)
    return np.degrees(np.arctan2(-v[..., 1], v[..., 2]))


def wrap_deg(angle: ArrayLike) -> Array:
    """Angles to (−180°, 180°]."""
    a = np.asarray(angle, dtype=float)
    return 180.0 - np.mod(180.0 - a, 360.0)


def _cross2(a: Array, b: Array) -> Array:
    """z-component of the cross product in the (y, z) plane: a_y b_z − a_z b_y."""
    return a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]


def base_joints(model: Model, mech: str, x: ArrayLike) -> tuple[Array, Array]:
    """A_i and C_i ``(n, 3)`` of mechanism ``mech`` at plane positions ``x : (n,)``."""
    v = model.values
    i = mech[1]
    x = np.asarray(x, dtype=float)
    th = np.radians(v[f"theta_{i}"])
    half = 0.5 * v[f"l_{i}0"] * np.array([0.0, -np.sin(th), np.cos(th)])
    O = np.stack([x, np.full_like(x, v[f"y_O{i}"]), np.full_like(x, v[f"z_O{i}"])], axis=-1)  # noqa: E741
    return O + half, O - half


def _mechanism_fk(model: Model, mech: str, q: Array, labels: Sequence[object]) -> dict[str, Array]:
    v = model.values
    i = mech[1]
    ja, jc = PROXIMAL[mech]
    qa_off, qc_off = v[f"dq{ja + 1}"], v[f"dq{jc + 1}"]
    x = v[f"d_e{i}"] + q[:, 0] + v["dq1"]
    A, C = base_joints(model, mech, x)
    B = A + v[f"l_{i}1"] * psi(q[:, ja] + qa_off)
    D = C + v[f"l_{i}3"] * psi(q[:, jc] + qc_off)
    BD = B - D
    n = np.linalg.norm(BD, axis=-1)
    l2, l4 = v[f"l_{i}2"], v[f"l_{i}4"]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = BD / n[:, None]
        h = (l4**2 - l2**2 + n**2) / (2.0 * n)
    s2 = l4**2 - h**2
    bad = ~(np.isfinite(s2) & (s2 >= 0.0) & (n > 0.0))
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise UnreachableError(
            f"pose {labels[k]}: mechanism {mech} cannot be assembled: |B{i}D{i}| = {n[k]:.3f} mm "
            f"with l_{i}2 = {l2:.3f}, l_{i}4 = {l4:.3f} mm ({int(bad.sum())} pose(s) affected)"
        )
    E = D + h[:, None] * u + np.sqrt(s2)[:, None] * perp(u)
    F = E + np.array([v[f"d_f{i}"] - v[f"d_e{i}"], 0.0, 0.0])
    return {f"A{i}": A, f"B{i}": B, f"C{i}": C, f"D{i}": D, f"E{i}": E, f"F{i}": F}


def forward(model: Model, q: ArrayLike, labels: Sequence[object] | None = None) -> Kinematics:
    """Forward kinematics of MODEL.md.

    Parameters
    ----------
    model : the kinematic parameters.
    q : (n, 6) or (6,) commanded joint values (q1 mm, q2 … q6 deg).
    labels : (n,) pose names used in error messages (default: row index).

    Raises
    ------
    UnreachableError
        If a five-bar cannot be assembled or the wrist direction is degenerate.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    if q.shape[-1] != 6:
        raise ValueError(f"q must have 6 columns (q1 … q6), got shape {q.shape}")
    labels = list(range(len(q))) if labels is None else list(labels)
    v = model.values
    pts = _mechanism_fk(model, "m1", q, labels) | _mechanism_fk(model, "m2", q, labels)
    dF = pts["F2"] - pts["F1"]
    u = dF / np.linalg.norm(dF, axis=-1, keepdims=True)
    q_de1 = angle_of(pts["E1"] - pts["D1"])
    gamma = np.radians(q_de1 + q[:, 5] + v["dq6"])
    sa = u[:, 1] * np.cos(gamma) + u[:, 2] * np.sin(gamma)
    alpha = np.arcsin(np.clip(sa, -1.0, 1.0))
    sb = (u[:, 1] * np.sin(gamma) - u[:, 2] * np.cos(gamma)) / np.cos(alpha)
    beta = np.arcsin(np.clip(sb, -1.0, 1.0))
    if (u[:, 0] <= 0.0).any():
        k = int(np.flatnonzero(u[:, 0] <= 0.0)[0])
        raise UnreachableError(f"pose {labels[k]}: F2 is not ahead of F1 along x_0")
    R = rot_x(gamma) @ rot_y(beta) @ rot_z(alpha)
    p_w = pts["F1"] + R[:, :, 0] * v["d_fw"]
    t_S = np.array([v["smr_x"], v["smr_y"], v["smr_z"]])
    p_S = p_w + R @ t_S
    return Kinematics(pts, R, p_w, p_S, q_de1)


def backlash_direction(q1_cmd: ArrayLike, q1_start: float, initial: float = 1.0) -> Array:
    """Sign s of the last non-zero change of the commanded q1 at each pose (MODEL.md).

    Parameters
    ----------
    q1_cmd : (n,) commanded q1 in the order the poses are visited (mm).
    q1_start : the commanded q1 the sequence starts from (home for a tool session, P1 for
        an ISO path), so that the first pose's move is ``q1_cmd[0] − q1_start``.
    initial : the direction taken for poses reached before q1 has moved at all. The carriage
        homes from below, so the project takes +1.

    Returns
    -------
    s : (n,) of +1.0 or −1.0.

    Examples
    --------
    >>> backlash_direction([10.0, 10.0, 5.0, 5.0, 8.0], 0.0).tolist()
    [1.0, 1.0, -1.0, -1.0, 1.0]
    """
    q1 = np.asarray(q1_cmd, dtype=float).ravel()
    step = np.sign(np.diff(q1, prepend=float(q1_start)))
    moved = step != 0
    # index of the last pose (so far) whose move was non-zero; −1 before the first one
    last = np.maximum.accumulate(np.where(moved, np.arange(len(q1)), -1))
    return np.where(last >= 0, step[np.maximum(last, 0)], float(np.sign(initial) or 1.0))


def backlash_lag(backlash: ArrayLike, s: ArrayLike) -> Array:
    """Where the carriage is against its command: ``−s·b_q1/2`` (mm), ``s`` from :func:`backlash_direction`."""
    return -0.5 * np.asarray(backlash, dtype=float) * np.asarray(s, dtype=float)


def carriage_q1(model: Model, q1_cmd: ArrayLike, q1_start: float) -> Array:
    """The q1 the guide really reaches, without the offset: ``q1_cmd − s·b_q1/2`` (mm).

    The carriage lags its command by half the lost motion, in the direction of the last move
    (:func:`backlash_direction`); :func:`forward` then adds q̃1 as for any q1.
    """
    q1 = np.asarray(q1_cmd, dtype=float).ravel()
    return q1 + backlash_lag(model["b_q1"], backlash_direction(q1, q1_start))


def with_backlash(model: Model, q: ArrayLike, q1_start: float) -> Array:
    """Commanded joints ``q : (n, 6)`` in visiting order with q1 replaced by :func:`carriage_q1`."""
    q = np.array(np.atleast_2d(q), dtype=float)
    q[:, 0] = carriage_q1(model, q[:, 0], q1_start)
    return q


def compensate_backlash(model: Model, q1_target: ArrayLike, q1_start: float) -> Array:
    """Commands that put the carriage on ``q1_target : (n,)``: ``q1_IK + s·b_q1/2`` (MODEL.md).

    ``s`` is the direction of the move into each pose, from the targets themselves (the
    compensation is smaller than any move between distinct poses).
    """
    q1 = np.asarray(q1_target, dtype=float).ravel()
    return q1 - backlash_lag(model["b_q1"], backlash_direction(q1, q1_start))


def _intersect(P: Array, r1: float, Q: Array, r2: float) -> tuple[Array, NDArray[np.bool_]]:
    """Circle intersection in the y_0 z_0 plane, on the positive side of P→Q.

    Returns the point X with |X − P| = r1, |X − Q| = r2 and cross(Q − P, X − P) > 0, and a
    boolean mask of the rows where the circles do not meet.
    """
    d_vec = Q - P
    d = np.linalg.norm(d_vec, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        e = d_vec / d[:, None]
        a = (r1**2 - r2**2 + d**2) / (2.0 * d)
    h2 = r1**2 - a**2
    bad = ~(np.isfinite(h2) & (h2 >= 0.0))
    X = P + a[:, None] * e + np.sqrt(np.where(bad, 0.0, h2))[:, None] * perp(e)
    return X, bad


def inverse(model: Model, p_S_W: ArrayLike, gamma: float = 180.0, labels: Sequence[object] | None = None) -> Array:
    """Closed-form inverse kinematics for the wrist at ``Rx(γ)`` (α = β = 0).

    Parameters
    ----------
    model : the kinematic parameters (offsets are subtracted from the joint values).
    p_S_W : (n, 3) or (3,) SMR targets in Φ_W (mm).
    gamma : wrist roll γ (deg); 180° is probe down.
    labels : (n,) pose names for error messages (default: row index).

    Returns
    -------
    q : (n, 6) commanded joint values, q2 … q6 wrapped to (−180°, 180°].

    Raises
    ------
    UnreachableError
        Naming the first pose whose target no working-mode configuration reaches.
    """
    p_W = np.atleast_2d(np.asarray(p_S_W, dtype=float))
    labels = list(range(len(p_W))) if labels is None else list(labels)
    v = model.values
    p_0 = to_base(model, p_W)
    R = rot_x(np.radians(gamma))
    t_S = np.array([v["smr_x"], v["smr_y"], v["smr_z"]])
    p_w = p_0 - R @ t_S
    F1 = p_w - np.array([v["d_fw"], 0.0, 0.0])
    q = np.empty((len(p_W), 6))
    q[:, 0] = F1[:, 0] - v["d_f1"] - v["dq1"]
    q_de1 = np.zeros(len(p_W))
    for mech in MECHANISMS:
        i = mech[1]
        ja, jc = PROXIMAL[mech]
        x = v[f"d_e{i}"] + q[:, 0] + v["dq1"]
        A, C = base_joints(model, mech, x)
        E = np.stack([x, F1[:, 1], F1[:, 2]], axis=-1)
        B, bad_b = _intersect(A, v[f"l_{i}1"], E, v[f"l_{i}2"])
        D, bad_d = _intersect(C, v[f"l_{i}3"], E, v[f"l_{i}4"])
        # the forward model's assembly mode puts E on the positive side of D→B
        bad_mode = _cross2(B - D, E - D) <= 0.0
        for bad, why in (
            (bad_b, f"B{i} (legs l_{i}1, l_{i}2)"),
            (bad_d, f"D{i} (legs l_{i}3, l_{i}4)"),
            (bad_mode & ~bad_b & ~bad_d, f"mechanism {mech} outside the assembly mode"),
        ):
            if bad.any():
                k = int(np.flatnonzero(bad)[0])
                raise UnreachableError(
                    f"pose {labels[k]}: target {np.round(p_W[k], 3).tolist()} mm (Φ_W) unreachable: {why}"
                )
        q[:, ja] = wrap_deg(angle_of(B - A) - v[f"dq{ja + 1}"])
        q[:, jc] = wrap_deg(angle_of(D - C) - v[f"dq{jc + 1}"])
        if mech == "m1":
            q_de1 = angle_of(E - D)
    q[:, 5] = wrap_deg(gamma - q_de1 - v["dq6"])
    return q
