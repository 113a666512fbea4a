"""Forward and inverse kinematics of MODEL.md."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from calib.kinematics import (
    SMR_BLOCK,
    UnreachableError,
    angle_of,
    forward,
    inverse,
    perp,
    psi,
    smr_positions,
    to_base,
    to_world,
    world_transform,
    wrap_deg,
)
from calib.model import Model, load_model
from calib.rotations import euler_xyz_to_matrix, rot_x, rot_y, rot_z

NOMINAL_PATH = Path(__file__).resolve().parents[1] / "raw" / "nominal.yaml"  # the spec's nominal.yaml
NOMINAL: Model = load_model(NOMINAL_PATH)
# the paper's Table 4 "identified" column, plus nonzero tool offsets
PERTURBED: Model = NOMINAL.replace(
    l_10=151.580,
    l_11=400.510,
    l_12=518.605,
    l_13=400.656,
    l_14=523.003,
    l_20=151.007,
    l_21=400.401,
    l_22=523.075,
    l_23=400.926,
    l_24=526.285,
    y_O1=-153.714,
    z_O1=305.442,
    y_O2=-156.169,
    z_O2=309.001,
    theta_1=148.906,
    theta_2=150.583,
    dq2=1.445,
    dq3=-0.730,
    dq4=1.521,
    dq5=-0.093,
    x_W=-115.587,
    y_W=-140.868,
    z_W=27.452,
    gamma_W=0.292,
    beta_W=-0.057,
    alpha_W=0.286,
    dq6=0.2,
    d_f1=60.3,
    smr_x=0.2,
    smr_y=-0.1,
    smr_z=60.3,
)
MODELS = {"nominal": NOMINAL, "perturbed": PERTURBED}

# ISO 9283 box in Φ_W, extended by 25 % for the property tests
ISO_CENTRE = np.array([15.0, -3.7, 106.6])
ISO_HALF = np.array([150.0, 60.0, 40.0])
BOX_HALF = 1.25 * ISO_HALF


def _angle_diff(a, b):
    return wrap_deg(np.asarray(a) - np.asarray(b))


def _q_diff(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Joint differences, angles wrapped to (−180°, 180°]."""
    d = np.asarray(q1 - q2, dtype=float)
    d[..., 1:] = _angle_diff(q1[..., 1:], q2[..., 1:])
    return d


def _random_q(rng: np.random.Generator, n: int, model: Model) -> np.ndarray:
    home = np.array(model.home_vector())
    spread = np.array([200.0, 15.0, 12.0, 15.0, 12.0, 40.0])
    return home + rng.uniform(-1.0, 1.0, (n, 6)) * spread


# --------------------------------------------------------------------------- helpers


def test_psi_perp_angle_of_wrap() -> None:
    np.testing.assert_allclose(psi(0.0), [0.0, 0.0, 1.0])
    np.testing.assert_allclose(psi(90.0), [0.0, -1.0, 0.0], atol=1e-16)
    np.testing.assert_allclose(perp([0.0, 1.0, 0.0]), [0.0, 0.0, 1.0])  # +90° about x: y -> z
    np.testing.assert_allclose(perp([0.0, 0.0, 1.0]), [0.0, -1.0, 0.0])
    phi = np.random.default_rng(10).uniform(-179.9, 179.9, 100)
    np.testing.assert_allclose(angle_of(psi(phi)), phi, atol=1e-12)
    np.testing.assert_allclose(angle_of(3.5 * psi(phi)), phi, atol=1e-12)
    np.testing.assert_allclose(wrap_deg([180.0, -180.0, 190.0, -190.0, 540.0, 0.0]), [180, 180, -170, 170, 180, 0])


def test_world_transform_and_round_trip() -> None:
    m = PERTURBED
    R, o = world_transform(m)
    np.testing.assert_allclose(R, euler_xyz_to_matrix(0.292, -0.057, 0.286), atol=1e-15)
    np.testing.assert_array_equal(o, [-115.587, -140.868, 27.452])
    p = np.random.default_rng(11).normal(0.0, 300.0, (50, 3))
    np.testing.assert_allclose(to_world(m, p), p @ R.T + o, atol=1e-12)
    np.testing.assert_allclose(to_base(m, to_world(m, p)), p, atol=1e-12)
    np.testing.assert_allclose(to_world(NOMINAL, [0.0, 0.0, 0.0]), [-110.0, -136.0, 30.0])


# --------------------------------------------------------------------------- forward, by hand


def test_forward_home_by_hand() -> None:
    k = forward(NOMINAL, NOMINAL.home_vector(), labels=["home"])
    P = {n: p[0] for n, p in k.points.items()}
    s, c = np.sin, np.cos
    r = np.radians
    # x_1 = d_e1 + q1 = 0, x_2 = d_e2 + q1 = 250; both five-bars have the same geometry.
    # A = O + (l0/2)[0, −sin θ, cos θ] = [x, −158 − 75·0.5, 308 − 75·0.866025] = [x, −195.5, 243.048095]
    # C = O − (l0/2)[…]                                                         = [x, −120.5, 372.951905]
    # B = A + 400 Ψ(−20°) = A + 400[0, sin 20°, cos 20°] = A + [0, 136.808057, 375.877048]
    #   = [x, −58.691943, 618.925143]
    # D = C + 400 Ψ(−45°) = C + [0, 282.842712, 282.842712] = [x, 162.342712, 655.794618]
    # B − D = [0, −221.034655, −36.869475], n = 224.088547, u = [0, −0.986372, −0.164531]
    # h = (520² − 520² + n²)/(2n) = n/2 = 112.044274, sqrt(520² − h²) = 507.785467
    # Perp(u) = [0, 0.164531, −0.986372]
    # E = D + h u + 507.785467 Perp(u) = [x, 135.371749, 136.494543]
    # F1 = E1 + [60 − 0, 0, 0] = [60, …], F2 = E2 + [190 − 250, 0, 0] = [190, …]
    A = np.array([0.0, -158 - 75 * s(r(150)), 308 + 75 * c(r(150))])
    C = np.array([0.0, -158 + 75 * s(r(150)), 308 - 75 * c(r(150))])
    B = A + 400 * np.array([0.0, s(r(20)), c(r(20))])
    D = C + 400 * np.array([0.0, s(r(45)), c(r(45))])
    n = np.linalg.norm(B - D)
    u = (B - D) / n
    E = D + (n / 2) * u + np.sqrt(520**2 - (n / 2) ** 2) * np.array([0.0, -u[2], u[1]])
    hand = {
        "A": [-195.5, 243.048095],
        "B": [-58.691943, 618.925143],
        "C": [-120.5, 372.951905],
        "D": [162.342712, 655.794618],
        "E": [135.371749, 136.494543],
    }
    exact = {"A": A, "B": B, "C": C, "D": D, "E": E}
    for i, x in ((1, 0.0), (2, 250.0)):
        for name in "ABCDE":
            np.testing.assert_allclose(P[f"{name}{i}"], [x, *hand[name]], atol=1e-6)
            np.testing.assert_allclose(P[f"{name}{i}"], exact[name] + [x, 0, 0], atol=1e-10)
    np.testing.assert_allclose(P["F1"], [60.0, *hand["E"]], atol=1e-6)
    np.testing.assert_allclose(P["F2"], [190.0, *hand["E"]], atol=1e-6)
    # q_DE1 = atan2(−(y_E − y_D), z_E − z_D) = atan2(26.970963, −519.300075) = 177.026892°
    # γ = q_DE1 + q6 = 177.026892°; u_F = [1, 0, 0] so α = asin(0) = 0, β = 0, R = Rx(γ)
    gamma = np.degrees(np.arctan2(-(E[1] - D[1]), E[2] - D[2]))
    assert gamma == pytest.approx(177.026892, abs=1e-6)
    assert k.q_DE1[0] == pytest.approx(gamma, abs=1e-10)
    np.testing.assert_allclose(k.R_0w[0], rot_x(r(gamma)), atol=1e-12)
    # p_w = F1 + 65 [1, 0, 0] = [125, 135.371749, 136.494543]
    np.testing.assert_allclose(k.p_w[0], [125.0, *hand["E"]], atol=1e-6)
    # p_S = p_w + Rx(γ)[0, 0, 60] = p_w + 60[0, −sin γ, cos γ] = [125, 132.259715, 76.575304] (Φ_0)
    #     = [15, −3.740285, 106.575304] in Φ_W (+ [−110, −136, 30]): the ISO box centre
    np.testing.assert_allclose(k.p_S[0], [125.0, 132.259715, 76.575304], atol=1e-6)
    np.testing.assert_allclose(k.p_S[0], k.p_w[0] + 60 * np.array([0.0, -s(r(gamma)), c(r(gamma))]), atol=1e-10)
    np.testing.assert_allclose(to_world(NOMINAL, k.p_S[0]), [15.0, -3.740285, 106.575304], atol=1e-6)


# --------------------------------------------------------------------------- forward, invariants


@pytest.mark.parametrize("name", MODELS)
def test_forward_invariants(name: str) -> None:
    m = MODELS[name]
    v = m.values
    q = _random_q(np.random.default_rng(12), 300, m)
    q = np.vstack([m.home_vector(), q])
    k = forward(m, q)
    P = k.points
    for i in (1, 2):
        x = v[f"d_e{i}"] + q[:, 0] + v["dq1"]
        for pt in "ABCDE":
            np.testing.assert_allclose(P[f"{pt}{i}"][:, 0], x, atol=1e-12)
        dist = lambda a, b, i=i: np.linalg.norm(P[f"{a}{i}"] - P[f"{b}{i}"], axis=1)  # noqa: E731
        np.testing.assert_allclose(dist("A", "C"), v[f"l_{i}0"], atol=1e-9)
        np.testing.assert_allclose(dist("A", "B"), v[f"l_{i}1"], atol=1e-9)
        np.testing.assert_allclose(dist("B", "E"), v[f"l_{i}2"], atol=1e-9)
        np.testing.assert_allclose(dist("C", "D"), v[f"l_{i}3"], atol=1e-9)
        np.testing.assert_allclose(dist("D", "E"), v[f"l_{i}4"], atol=1e-9)
        mid = 0.5 * (P[f"A{i}"] + P[f"C{i}"])
        np.testing.assert_allclose(mid[:, 1:], np.tile([v[f"y_O{i}"], v[f"z_O{i}"]], (len(q), 1)), atol=1e-9)
        ja, jc = (2 * i - 1, 2 * i)  # columns of q_a, q_c
        np.testing.assert_allclose(
            _angle_diff(angle_of(P[f"B{i}"] - P[f"A{i}"]), q[:, ja] + v[f"dq{ja + 1}"]), 0.0, atol=1e-9
        )
        np.testing.assert_allclose(
            _angle_diff(angle_of(P[f"D{i}"] - P[f"C{i}"]), q[:, jc] + v[f"dq{jc + 1}"]), 0.0, atol=1e-9
        )
        # assembly mode: E on the positive (+90° about x_0) side of D→B
        BD, ED = P[f"B{i}"] - P[f"D{i}"], P[f"E{i}"] - P[f"D{i}"]
        assert (BD[:, 1] * ED[:, 2] - BD[:, 2] * ED[:, 1] > 0).all()
        np.testing.assert_allclose(
            P[f"F{i}"] - P[f"E{i}"], np.tile([v[f"d_f{i}"] - v[f"d_e{i}"], 0, 0], (len(q), 1)), atol=1e-12
        )
    dF = P["F2"] - P["F1"]
    uF = dF / np.linalg.norm(dF, axis=1, keepdims=True)
    R = k.R_0w
    np.testing.assert_allclose(R[:, :, 0], uF, atol=1e-12)
    np.testing.assert_allclose(R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    # p_w on F1→F2 at distance d_fw from F1
    np.testing.assert_allclose(k.p_w, P["F1"] + v["d_fw"] * uF, atol=1e-9)
    t_S = np.array([v["smr_x"], v["smr_y"], v["smr_z"]])
    np.testing.assert_allclose(k.p_S, k.p_w + R @ t_S, atol=1e-9)
    # R = Rx(γ) Ry(β) Rz(α) with γ = q_DE1 + q6 + q̃6, q_DE1 the angle of D1→E1
    np.testing.assert_allclose(_angle_diff(k.q_DE1, angle_of(P["E1"] - P["D1"])), 0.0, atol=1e-12)
    gamma = np.radians(k.q_DE1 + q[:, 5] + v["dq6"])
    Ryz = np.swapaxes(rot_x(gamma), 1, 2) @ R  # = Ry(β) Rz(α)
    beta = np.arcsin(Ryz[:, 0, 2])
    alpha = np.arctan2(-Ryz[:, 0, 1], Ryz[:, 0, 0])
    np.testing.assert_allclose(rot_x(gamma) @ rot_y(beta) @ rot_z(alpha), R, atol=1e-12)
    assert np.abs(alpha).max() > 1e-3 and np.abs(beta).max() > 1e-3  # general poses tilt the wrist


def test_forward_identical_five_bars_keep_wrist_level() -> None:
    # nominal model, q4 = q2 and q5 = q3: E1, E2 (so F1, F2) share y, z, u_F = x_0, α = β = 0
    q = _random_q(np.random.default_rng(16), 100, NOMINAL)
    q[:, 3:5] = q[:, 1:3]
    k = forward(NOMINAL, q)
    np.testing.assert_allclose(k.points["F1"][:, 1:], k.points["F2"][:, 1:], atol=1e-12)
    gamma = np.radians(k.q_DE1 + q[:, 5])
    np.testing.assert_allclose(k.R_0w, rot_x(gamma), atol=1e-12)


def test_batched_forward_equals_single() -> None:
    m = PERTURBED
    q = _random_q(np.random.default_rng(13), 20, m)
    kb = forward(m, q)
    for j, qj in enumerate(q):
        k1 = forward(m, qj)  # a (6,) vector is one pose
        for name, p in kb.points.items():
            np.testing.assert_allclose(k1.points[name][0], p[j], atol=1e-12, rtol=0)
        np.testing.assert_allclose(k1.R_0w[0], kb.R_0w[j], atol=1e-14, rtol=0)
        np.testing.assert_allclose(k1.p_w[0], kb.p_w[j], atol=1e-12, rtol=0)
        np.testing.assert_allclose(k1.p_S[0], kb.p_S[j], atol=1e-12, rtol=0)
        np.testing.assert_allclose(k1.q_DE1[0], kb.q_DE1[j], atol=1e-12, rtol=0)
    assert kb.R_0w.shape == (20, 3, 3) and kb.p_S.shape == (20, 3) and kb.q_DE1.shape == (20,)
    assert set(kb.points) == {f"{p}{i}" for p in "ABCDEF" for i in (1, 2)}


def test_forward_unassemblable_names_pose_label() -> None:
    # with 300 mm distal links, spreading the proximal links (|B1 D1| ≈ 736 mm > 600) breaks m1
    short = NOMINAL.replace(l_12=300.0, l_14=300.0)
    home = np.array(short.home_vector())
    spread = home.copy()
    spread[1:3] = [-90.0, 90.0]
    with pytest.raises(UnreachableError, match="pose spread") as exc:
        forward(short, np.vstack([home, home, spread]), labels=["home", "home2", "spread"])
    assert "m1" in str(exc.value)
    with pytest.raises(UnreachableError, match="pose 1:"):
        forward(short, np.vstack([home, spread]))  # default label: row index
    # m2 too short to reach even at home: |B2 D2| = 224.09 > 100 + 100
    with pytest.raises(UnreachableError, match=r"pose P7.*m2"):
        forward(NOMINAL.replace(l_22=100.0, l_24=100.0), home, labels=["P7"])
    bad = home.copy()
    bad[3] = np.nan
    with pytest.raises(UnreachableError, match="pose nan-pose"):
        forward(NOMINAL, bad, labels=["nan-pose"])


def test_forward_shape_check() -> None:
    with pytest.raises(ValueError, match="6 columns"):
        forward(NOMINAL, np.zeros((3, 5)))
    with pytest.raises(ValueError, match="6 columns"):
        smr_positions(NOMINAL, np.zeros((3, 5)))


# --------------------------------------------------------------------------- the lean SMR path

#: the whole workspace the tests reach without a five-bar coming apart: home ± this
WIDE_SPREAD = np.array([400.0, 40.0, 35.0, 40.0, 35.0, 180.0])
SMR_TOL = 1e-12  # mm: smr_positions is forward's p_S to rounding


@pytest.mark.parametrize("name", MODELS)
@pytest.mark.parametrize("n", [1, 7, SMR_BLOCK, 2 * SMR_BLOCK + 3])
def test_smr_positions_equal_forward(name: str, n: int) -> None:
    m = MODELS[name]
    rng = np.random.default_rng(16)
    q = np.array(m.home_vector()) + rng.uniform(-1.0, 1.0, (n, 6)) * WIDE_SPREAD
    p_S = forward(m, q).p_S
    q_before = q.copy()
    fast = smr_positions(m, q)
    np.testing.assert_array_equal(q, q_before)  # its work arrays are its own
    assert fast.shape == (n, 3)
    np.testing.assert_allclose(fast, p_S, atol=SMR_TOL, rtol=0)
    np.testing.assert_allclose(smr_positions(m, q, world=True), to_world(m, p_S), atol=SMR_TOL, rtol=0)
    if n == 1:
        np.testing.assert_allclose(smr_positions(m, q[0]), p_S, atol=SMR_TOL, rtol=0)  # a (6,) vector


@pytest.mark.parametrize("name", MODELS)
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(s=st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=6, max_size=6))
def test_smr_positions_equal_forward_anywhere(name: str, s: list[float]) -> None:
    m = MODELS[name]
    q = np.array(m.home_vector()) + np.array(s) * WIDE_SPREAD
    try:
        p_S = forward(m, q).p_S
    except UnreachableError:
        assume(False)
    np.testing.assert_allclose(smr_positions(m, q), p_S, atol=SMR_TOL, rtol=0)


def test_smr_positions_errors_are_forwards() -> None:
    # the pose forward cannot assemble in the second block: the same message, the same label
    short = NOMINAL.replace(l_12=300.0, l_14=300.0)
    home = np.array(short.home_vector())
    q = np.repeat(home[None], SMR_BLOCK + 10, axis=0)
    q[SMR_BLOCK + 5, 1:3] = [-90.0, 90.0]
    labels = [f"P{k}" for k in range(len(q))]
    for given_labels, name in ((labels, f"P{SMR_BLOCK + 5}"), (None, str(SMR_BLOCK + 5))):
        with pytest.raises(UnreachableError) as fast:
            smr_positions(short, q, labels=given_labels)
        with pytest.raises(UnreachableError) as ref:
            forward(short, q, labels=given_labels)
        assert str(fast.value) == str(ref.value)
        assert str(fast.value).startswith(f"pose {name}: mechanism m1 cannot be assembled")
    # a NaN carriage position is forward's error too
    bad = home.copy()
    bad[0] = np.nan
    with pytest.raises(UnreachableError, match="pose nan-pose: mechanism m1"):
        smr_positions(NOMINAL, bad, labels=["nan-pose"])
    # F2 behind F1 at every pose
    with pytest.raises(UnreachableError, match="pose 0: F2 is not ahead of F1 along x_0"):
        smr_positions(NOMINAL.replace(d_f2=NOMINAL["d_f1"] - 1.0), np.vstack([home, home]))


def test_smr_positions_nan_wrist_roll_is_forwards() -> None:
    # forward does not refuse a NaN q6 (nothing in the five-bars depends on it): NaN p_S
    q = np.repeat(np.array(NOMINAL.home_vector())[None], 3, axis=0)
    q[1, 5] = np.nan
    fast = smr_positions(NOMINAL, q)
    assert np.isnan(fast[1]).all() and np.isfinite(fast[[0, 2]]).all()
    np.testing.assert_allclose(fast[[0, 2]], forward(NOMINAL, q[[0, 2]]).p_S, atol=SMR_TOL, rtol=0)


# --------------------------------------------------------------------------- inverse


#: the round trip's tolerance (mm, deg): rounding, in the ISO box
ROUND_TRIP_TOL = 1e-9
#: ... and anywhere the IK reaches: near the workspace's edge a five-bar's circle intersection
#: is ill-conditioned and multiplies the rounding (1.1e-9 mm seen 600 mm out, γ 107°)
EDGE_ROUND_TRIP_TOL = 1e-8


def _check_round_trip(m: Model, p_W: np.ndarray, gamma: float, tol: float = ROUND_TRIP_TOL) -> None:
    q = inverse(m, p_W, gamma)
    assert q.shape == (len(p_W), 6)
    assert (np.abs(q[:, 1:]) <= 180.0).all()
    k = forward(m, q)
    np.testing.assert_allclose(to_world(m, k.p_S), p_W, atol=tol, rtol=0)
    np.testing.assert_allclose(k.R_0w, np.broadcast_to(rot_x(np.radians(gamma)), k.R_0w.shape), atol=tol, rtol=0)
    q2 = inverse(m, to_world(m, k.p_S), gamma)
    np.testing.assert_allclose(_q_diff(q2, q), 0.0, atol=tol, rtol=0)


_coord = st.floats(-1.0, 1.0, allow_nan=False)


@pytest.mark.parametrize("name", MODELS)
@settings(max_examples=200, deadline=None)
@given(s=st.tuples(_coord, _coord, _coord), gamma=st.floats(170.0, 190.0, allow_nan=False))
def test_inverse_round_trip_property(name: str, s: tuple[float, float, float], gamma: float) -> None:
    p = ISO_CENTRE + np.array(s) * BOX_HALF
    _check_round_trip(MODELS[name], p[None, :], gamma)


@pytest.mark.parametrize("name", MODELS)
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(s=st.tuples(_coord, _coord, _coord), gamma=st.floats(90.0, 270.0, allow_nan=False))
def test_inverse_round_trip_anywhere_reachable(name: str, s: tuple[float, float, float], gamma: float) -> None:
    """Beyond the ISO box: any target the IK accepts (±600 mm, γ over half a turn) round-trips."""
    p = ISO_CENTRE + np.array(s) * np.array([600.0, 600.0, 600.0])
    try:
        inverse(MODELS[name], p, gamma)
    except UnreachableError:
        assume(False)
    _check_round_trip(MODELS[name], p[None, :], gamma, EDGE_ROUND_TRIP_TOL)


def test_inverse_round_trip_near_the_edge() -> None:
    # the example hypothesis found 1.1e-9 mm off: 600 mm out, the wrist rolled to 107°
    p = ISO_CENTRE + np.array([-0.25, -0.10546875, -0.8448279499274012]) * 600.0
    _check_round_trip(MODELS["perturbed"], p[None, :], 107.25, EDGE_ROUND_TRIP_TOL)


@pytest.mark.parametrize("name", MODELS)
@pytest.mark.parametrize("gamma", [170.0, 180.0, 190.0])
def test_inverse_round_trip_batch(name: str, gamma: float) -> None:
    rng = np.random.default_rng(14)
    p = ISO_CENTRE + rng.uniform(-1.0, 1.0, (2000, 3)) * BOX_HALF
    corners = ISO_CENTRE + np.array(np.meshgrid(*[[-1, 1]] * 3)).reshape(3, -1).T * BOX_HALF
    _check_round_trip(MODELS[name], np.vstack([p, corners]), gamma)


def test_batched_inverse_equals_single() -> None:
    p = ISO_CENTRE + np.random.default_rng(15).uniform(-1.0, 1.0, (20, 3)) * ISO_HALF
    qb = inverse(PERTURBED, p, 182.0)
    for j in range(len(p)):
        np.testing.assert_allclose(inverse(PERTURBED, p[j], 182.0)[0], qb[j], atol=1e-12, rtol=0)


def test_inverse_of_home_is_home() -> None:
    # nominal home has α = β = 0, so it is inside the IK and IK must find the same branch
    k = forward(NOMINAL, NOMINAL.home_vector())
    q = inverse(NOMINAL, to_world(NOMINAL, k.p_S), gamma=float(k.q_DE1[0]))
    np.testing.assert_allclose(_q_diff(q[0], np.array(NOMINAL.home_vector())), 0.0, atol=1e-9)


def test_inverse_iso_points_probe_down() -> None:
    signs = np.array(
        [[0, 0, 0], [-1, -1, -1], [1, -1, -1], [1, 1, -1], [-1, 1, -1], [-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]],
        dtype=float,
    )
    points = ISO_CENTRE + 0.8 * signs * ISO_HALF
    for m in MODELS.values():
        _check_round_trip(m, points, 180.0)


@pytest.mark.parametrize("name", MODELS)
def test_inverse_unreachable_names_label(name: str) -> None:
    m = MODELS[name]
    good = ISO_CENTRE
    far = ISO_CENTRE + np.array([0.0, 0.0, 2000.0])  # 2 m above the workspace
    with pytest.raises(UnreachableError, match="pose P9") as exc:
        inverse(m, np.vstack([good, good, far]), 180.0, labels=["P1", "P1b", "P9"])
    assert "unreachable" in str(exc.value)
    with pytest.raises(UnreachableError, match="pose 1:"):
        inverse(m, np.vstack([good, far]))  # default label: row index
    # (x is not limited: the linear guide has no travel limit in the model)
    for target in ([15.0, -2000.0, 0.0], [15.0, 2000.0, 100.0], [15.0, -3.7, -2000.0]):
        with pytest.raises(UnreachableError, match="pose far"):
            inverse(m, target, 180.0, labels=["far"])


def test_in_world_moves_every_point_and_the_wrist() -> None:
    model = load_model(NOMINAL_PATH).replace(
        x_W=-115.587, y_W=-140.868, z_W=27.452, gamma_W=0.292, beta_W=-0.057, alpha_W=0.286
    )
    q = np.array(model.home_vector())[None] + np.array([[10.0, 3.0, -2.0, 3.0, -2.0, 1.0]])
    kin = forward(model, q)
    world = kin.in_world(model)
    for name, p in kin.points.items():
        np.testing.assert_allclose(world.points[name], to_world(model, p), atol=1e-12)
    np.testing.assert_allclose(world.p_S, to_world(model, kin.p_S), atol=1e-12)
    R_W0, _ = world_transform(model)
    np.testing.assert_allclose(world.R_0w, R_W0 @ kin.R_0w, atol=1e-15)
