"""Forward and inverse kinematics of MedRUE (docs/MODEL.md), batched over poses.

Conventions: q : (n, 6) joint values (q1 mm, q2 … q6 deg) as commanded; the model's
offsets are added inside, and its error maps (:mod:`calib.error_maps`: the joints' transmission
errors, the carriage's straightness and q1's scale) are applied around the geometric model.
Points are in Φ_0 unless a name ends in ``_W``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from calib.error_maps import ErrorMaps, carriage_motion, carriage_shift, joint_errors
from calib.model import Model
from calib.rotations import euler_xyz_to_matrix, rot_x, rot_y, rot_z

MECHANISMS = ("m1", "m2")
JOINT_POINTS = ("A", "B", "C", "D", "E", "F")
#: proximal joint columns (qa, qc) of each mechanism in q : (n, 6)
PROXIMAL = {"m1": (1, 2), "m2": (3, 4)}
#: fixed-point steps of :func:`inverse` through a model's error maps: each step shrinks the
#: error by the maps' slope (≤ 1e-4), so two reach rounding and the rest are margin
MAP_STEPS = 4

Array = NDArray[np.float64]


class UnreachableError(ValueError):
    """A target or joint vector outside the robot's working mode."""


@dataclass(frozen=True)
class Kinematics:
    """Every point of docs/MODEL.md for n poses, in Φ_0.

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


def _label(labels: Sequence[object] | None, k: int) -> object:
    """How an error message names pose ``k``: its label, else its row index."""
    return k if labels is None else labels[k]


def _mechanism_fk(model: Model, mech: str, q: Array, labels: Sequence[object] | None) -> dict[str, Array]:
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
            f"pose {_label(labels, k)}: mechanism {mech} cannot be assembled: |B{i}D{i}| = {n[k]:.3f} mm "
            f"with l_{i}2 = {l2:.3f}, l_{i}4 = {l4:.3f} mm ({int(bad.sum())} pose(s) affected)"
        )
    E = D + h[:, None] * u + np.sqrt(s2)[:, None] * perp(u)
    F = E + np.array([v[f"d_f{i}"] - v[f"d_e{i}"], 0.0, 0.0])
    return {f"A{i}": A, f"B{i}": B, f"C{i}": C, f"D{i}": D, f"E{i}": E, f"F{i}": F}


def forward(model: Model, q: ArrayLike, labels: Sequence[object] | None = None) -> Kinematics:
    """Forward kinematics of docs/MODEL.md.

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
    labels = None if labels is None else list(labels)
    if not model.maps.empty:
        kin = forward(model.with_maps(ErrorMaps()), q + joint_errors(model.maps, q), labels)
        move = lambda p: p + carriage_shift(model.maps, q[:, 0], p)  # noqa: E731
        wx, wy, wz = carriage_motion(model.maps, q[:, 0])[:, 3:].T
        zero = np.zeros_like(wx)
        skew = np.stack([zero, -wz, wy, wz, zero, -wx, -wy, wx, zero], axis=-1).reshape(-1, 3, 3)
        R_0w = kin.R_0w + skew @ kin.R_0w  # a rotation of tens of µrad, to first order
        return Kinematics({k: move(p) for k, p in kin.points.items()}, R_0w, move(kin.p_w), move(kin.p_S), kin.q_DE1)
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
        raise UnreachableError(f"pose {_label(labels, k)}: F2 is not ahead of F1 along x_0")
    R = rot_x(gamma) @ rot_y(beta) @ rot_z(alpha)
    p_w = pts["F1"] + R[:, :, 0] * v["d_fw"]
    t_S = np.array([v["smr_x"], v["smr_y"], v["smr_z"]])
    p_S = p_w + R @ t_S
    return Kinematics(pts, R, p_w, p_S, q_de1)


#: poses per block of :func:`smr_positions`: its (5, b) and (2, b) work arrays then stay in
#: a core's L2 cache instead of streaming through memory, and numpy's per-call overhead is
#: spread over enough poses not to count
SMR_BLOCK = 8192


@dataclass(frozen=True)
class _SmrConstants:
    """A model's parameters as :func:`smr_positions` uses them; (2, 1) columns are per mechanism (m1, m2).

    The five-bar of mechanism i in its plane x = x_i: ``A − C = l_i0 Ψ(θ_i)`` about ``O_i``,
    ``B = A + l_i1 Ψ(qa)``, ``D = C + l_i3 Ψ(qc)``, and ``E − D = f (B − D) + g ⊥(B − D)`` with
    ``f = h/|BD| = ½ + ½ (l_i4² − l_i2²) / |BD|²`` and ``g = s/|BD| = sqrt(l_i4² / |BD|² − f²)``.
    """

    offsets: Array  # (5, 1) dq2 … dq6 (deg), to the rows q2 … q6
    A_y: Array
    A_z: Array
    C_y: Array
    C_z: Array
    l_1: Array  # B − A
    l_3: Array  # D − C
    half_k: Array  # ½ (l_i4² − l_i2²)
    l_4_sq: Array
    inv_l_14: float  # 1 / |E1 − D1|, which l_14 is by construction
    x_F1: float  # F1_x − q1 = d_f1 + dq1
    dF_x: float  # F2_x − F1_x = d_f2 − d_f1
    t: tuple[float, float, float]  # the SMR in the wrist frame, d_fw along its x added


def _smr_constants(model: Model) -> _SmrConstants:
    v = model.values
    col = lambda a, b: np.array([[a], [b]])  # noqa: E731
    theta = np.radians([v["theta_1"], v["theta_2"]])
    half_y = -0.5 * np.array([v["l_10"], v["l_20"]]) * np.sin(theta)
    half_z = 0.5 * np.array([v["l_10"], v["l_20"]]) * np.cos(theta)
    y_O, z_O = np.array([v["y_O1"], v["y_O2"]]), np.array([v["z_O1"], v["z_O2"]])
    l2_sq, l4_sq = np.array([v["l_12"], v["l_22"]]) ** 2, np.array([v["l_14"], v["l_24"]]) ** 2
    return _SmrConstants(
        offsets=np.array([[v["dq2"]], [v["dq3"]], [v["dq4"]], [v["dq5"]], [v["dq6"]]]),
        A_y=(y_O + half_y)[:, None],
        A_z=(z_O + half_z)[:, None],
        C_y=(y_O - half_y)[:, None],
        C_z=(z_O - half_z)[:, None],
        l_1=col(v["l_11"], v["l_21"]),
        l_3=col(v["l_13"], v["l_23"]),
        half_k=(0.5 * (l4_sq - l2_sq))[:, None],
        l_4_sq=l4_sq[:, None],
        inv_l_14=1.0 / v["l_14"],
        x_F1=v["d_f1"] + v["dq1"],
        dF_x=v["d_f2"] - v["d_f1"],
        t=(v["smr_x"] + v["d_fw"], v["smr_y"], v["smr_z"]),
    )


def _smr_block(k: _SmrConstants, q: Array, out: Array) -> None:
    """:func:`smr_positions` of one block: ``q : (b, 6)`` into ``out : (b, 3)``, in Φ_0.

    Every intermediate is one (5, b), (2, b) or (b,) array, updated in place where it can be.
    The wrist angles are never formed: with ``E1 − D1 = l_14 [0, −sin φ, cos φ]`` (φ the angle
    of L14), ``γ = φ + q6`` by the angle sum, ``sin α = u·[0, cos γ, sin γ]`` and
    ``cos α = sqrt(1 − sin² α)`` (α, β are in (−90°, 90°)), and the same for β.
    """
    # (5, b), one row per joint; a copy always (ascontiguousarray would hand back q itself
    # for one pose, and the caller's q would be changed in place)
    angle = np.array(q[:, 1:6].T, order="C")
    angle += k.offsets
    angle *= np.pi / 180.0
    sin, cos = np.sin(angle), np.cos(angle)  # rows qa1, qc1, qa2, qc2, q6
    # the five-bars, rows m1 and m2
    D_y = k.l_3 * sin[1:4:2]
    np.subtract(k.C_y, D_y, out=D_y)
    D_z = k.l_3 * cos[1:4:2]
    D_z += k.C_z
    BD_y = k.l_1 * sin[0:4:2]
    np.subtract(k.A_y, BD_y, out=BD_y)
    BD_y -= D_y
    BD_z = k.l_1 * cos[0:4:2]
    BD_z += k.A_z
    BD_z -= D_z
    inv_sq = BD_y * BD_y
    inv_sq += BD_z * BD_z
    np.divide(1.0, inv_sq, out=inv_sq)  # 1 / |BD|²
    f = k.half_k * inv_sq
    f += 0.5
    g = k.l_4_sq * inv_sq
    g -= f * f
    np.sqrt(g, out=g)  # NaN where the five-bar cannot be assembled
    DE_y = f * BD_y
    DE_y -= g * BD_z
    DE_z = f * BD_z
    DE_z += g * BD_y
    E_y, E_z = D_y, D_z
    E_y += DE_y
    E_z += DE_z
    # u ∝ F2 − F1; its norm 1/|F2 − F1| is kept aside
    u_y = E_y[1] - E_y[0]
    u_z = E_z[1] - E_z[0]
    inv_F = u_y * u_y
    inv_F += u_z * u_z
    inv_F += k.dF_x**2
    np.sqrt(inv_F, out=inv_F)
    np.divide(1.0, inv_F, out=inv_F)
    # cos γ, sin γ from φ (of E1 − D1) and q6
    c6, s6 = cos[4], sin[4]
    cos_g = DE_z[0] * c6
    cos_g += DE_y[0] * s6
    cos_g *= k.inv_l_14
    sin_g = DE_z[0] * s6
    sin_g -= DE_y[0] * c6
    sin_g *= k.inv_l_14
    sin_a = u_y * cos_g
    sin_a += u_z * sin_g
    sin_a *= inv_F
    sin_b = u_y * sin_g
    sin_b -= u_z * cos_g
    sin_b *= inv_F
    cos_a = sin_a * sin_a
    np.subtract(1.0, cos_a, out=cos_a)
    np.sqrt(cos_a, out=cos_a)
    sin_b /= cos_a  # |sin β| ≤ 1 but for rounding: where not, NaN, and forward() takes the block
    cos_b = sin_b * sin_b
    np.subtract(1.0, cos_b, out=cos_b)
    np.sqrt(cos_b, out=cos_b)
    # p_S = F1 + Rx(γ) Ry(β) Rz(α) t, inside out
    t_x, t_y, t_z = k.t
    w_x = cos_a * t_x
    w_x -= sin_a * t_y
    w_y = sin_a * t_x
    w_y += cos_a * t_y
    v_x = cos_b * w_x
    v_x += sin_b * t_z
    v_z = cos_b * t_z
    v_z -= sin_b * w_x
    v_x += q[:, 0]
    v_x += k.x_F1
    out[:, 0] = v_x
    p_y = cos_g * w_y
    p_y -= sin_g * v_z
    p_y += E_y[0]
    out[:, 1] = p_y
    p_z = sin_g * w_y
    p_z += cos_g * v_z
    p_z += E_z[0]
    out[:, 2] = p_z


def smr_positions(model: Model, q: ArrayLike, labels: Sequence[object] | None = None, world: bool = False) -> Array:
    """The SMR centre p_S alone: ``forward(model, q, labels).p_S``, about seven times faster.

    For the hot loops (a least-squares residual over thousands of shots): blocks of
    :data:`SMR_BLOCK` poses, in place, the wrist's rotation applied without its angles
    (:func:`_smr_block`). Equal to :func:`forward` to rounding (≤ 1e-12 mm, tested). A block
    with a pose the lean path cannot compute (a five-bar that cannot be assembled, NaN) is
    handed to :func:`forward`, so the errors are its errors, word for word.

    Parameters
    ----------
    model : the kinematic parameters.
    q : (n, 6) or (6,) commanded joint values (q1 mm, q2 … q6 deg).
    labels : (n,) pose names used in error messages (default: row index).
    world : p_S in Φ_W instead of Φ_0.

    Returns
    -------
    p_S : (n, 3) in Φ_0 (or Φ_W), mm.

    Raises
    ------
    UnreachableError
        As :func:`forward`.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    if q.ndim != 2 or q.shape[-1] != 6:
        raise ValueError(f"q must have 6 columns (q1 … q6), got shape {q.shape}")
    if not model.maps.empty:
        p_S = smr_positions(model.with_maps(ErrorMaps()), q + joint_errors(model.maps, q), labels)
        p_S += carriage_shift(model.maps, q[:, 0], p_S)
        return to_world(model, p_S) if world else p_S
    k = _smr_constants(model)
    p_S = np.empty((len(q), 3))
    for start in range(0, len(q), SMR_BLOCK):
        block = slice(start, start + SMR_BLOCK)
        if k.dF_x > 0.0:
            with np.errstate(invalid="ignore", divide="ignore"):
                _smr_block(k, q[block], p_S[block])
            if np.isfinite(p_S[block]).all():
                continue
        names = range(len(q))[block] if labels is None else list(labels)[block]
        p_S[block] = forward(model, q[block], labels=names).p_S
    return to_world(model, p_S) if world else p_S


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
    if not model.maps.empty:
        # the commands whose mapped motion reaches the target: q + e(q) is the geometric
        # model's answer for the target less the carriage's shift at q1
        geometric = model.with_maps(ErrorMaps())
        q = inverse(geometric, p_W, gamma, labels)
        p_geo = to_base(model, p_W)
        for _ in range(MAP_STEPS):
            p_geo = to_base(model, p_W) - carriage_shift(model.maps, q[:, 0], p_geo)
            q = inverse(geometric, to_world(model, p_geo), gamma, labels) - joint_errors(model.maps, q)
        return q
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
