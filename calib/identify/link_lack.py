"""The link sessions against the fitted model: what the model leaves at the link nests.

A link session shoots every nest of a mechanism at about 50 poses in which its proximal joints
move widely. Its circle fits are in the frames of neighbouring links, where a joint's
transmission error does not show (it moves a nest along its circle). Against the whole fitted
model it does: at each pose the model places every link (its two joints' points, Φ_0), and a
nest is a point fixed to its link. Each nest's place on its link is taken as the mean over the
session's poses of its shots seen from the link as the model places it (3 numbers per nest,
what the nests' positions on the links are to the model), and what is left is how far the model
misses the nests pose by pose: with the maps, and with the same 37 parameters without them.

A link's frame here (``link_frames``): origin at its joint nearer the base, x along the link to
its other joint, z = x_0 (the five-bar's plane is the y_0 z_0 plane), y = z × x. The joints of
each link come from :data:`calib.identify.topology.JOINT_LINKS`.

Examples
--------
>>> import numpy as np
>>> from calib.model import load_model
>>> from calib.workflow_files import nominal_model
>>> model = load_model(nominal_model())
>>> q = np.array([[0.0, -20.0, -45.0, -20.0, -45.0, 0.0], [0.0, 10.0, -60.0, -20.0, -45.0, 0.0]])
>>> o, R = link_frames(model, q, "m1")["L11"]
>>> o.shape, R.shape, bool(np.allclose(R[:, :, 2], [1.0, 0.0, 0.0]))
((2, 3), (2, 3, 3), True)
>>> p_0 = o + np.einsum("nij,j->ni", R, [5.0, 2.0, 30.0])  # a nest fixed to L11
>>> float(np.abs(link_residuals(model, p_0, q, ["N1", "N1"], {"N1": "L11"}, "m1")).max()) < 1e-12
True
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from calib.error_maps import ErrorMaps
from calib.identify.topology import BASE, JOINT_LINKS
from calib.kinematics import PROXIMAL, forward
from calib.model import Model

__all__ = ["LINK_JOINTS", "link_frames", "link_lack_rows", "link_residuals", "nest_residuals", "without_left_out"]

Array = NDArray[np.float64]

#: each link's two joints (by the link's digit), the one nearer the base first
LINK_JOINTS: dict[str, tuple[str, str]] = {
    d: tuple(j for j, pair in JOINT_LINKS.items() if d in pair)  # type: ignore[misc]
    for d in sorted({d for pair in JOINT_LINKS.values() for d in pair} - {BASE})
}
#: the five-bar's plane normal in Φ_0 (kinematics: the links move in the y_0 z_0 plane)
NORMAL_0 = np.array([1.0, 0.0, 0.0])


def without_left_out(table: pd.DataFrame, left_out: pd.DataFrame | None) -> pd.DataFrame:
    """A session's ``table`` without the shots its circle fits left out (``left_out``: the
    :data:`calib.fit.robust.OUTLIER_COLUMNS` table of its axes stage, matched by file line);
    whole when there are none, or when it has no line numbers (a table made by hand)."""
    if left_out is None or left_out.empty or "line" not in table:
        return table
    return table[~table["line"].isin(set(left_out["line"].astype(int)))]


def link_frames(model: Model, q: Array, mech: str) -> dict[str, tuple[Array, Array]]:
    """Every link of ``mech`` as ``model`` places it at the commanded ``q : (n, 6)``: link name
    (``L11`` …) -> (origin ``(n, 3)``, rotation ``(n, 3, 3)`` whose columns are its x, y, z), Φ_0."""
    points = forward(model, q).points
    i, out = mech[1], {}
    for digit, (near, far) in LINK_JOINTS.items():
        o, end = points[f"{near}{i}"], points[f"{far}{i}"]
        x = (end - o) / np.linalg.norm(end - o, axis=1, keepdims=True)
        z = np.broadcast_to(NORMAL_0, x.shape)
        out[f"L{i}{digit}"] = (o, np.stack([x, np.cross(z, x), z], axis=-1))
    return out


def nest_residuals(p_0: Array, o: Array, R: Array, nest: Sequence[object]) -> Array:
    """``(n, 3)`` each shot less its nest's place on its link: shot k ``p_0[k]`` is of nest
    ``nest[k]``, whose link is at origin ``o[k]`` with rotation ``R[k]`` (``(n, 3)``, ``(n, 3, 3)``),
    and a nest's place is the mean of its shots seen from its link."""
    p_0 = np.asarray(p_0, dtype=float)
    local = np.einsum("nji,nj->ni", R, p_0 - o)
    labels = np.asarray(nest, dtype=object)
    place = np.zeros_like(local)
    for name in dict.fromkeys(labels.tolist()):
        rows = labels == name
        place[rows] = local[rows].mean(axis=0)
    return p_0 - (o + np.einsum("nij,nj->ni", R, place))


def link_residuals(
    model: Model, p_0: Array, q: Array, nests: Sequence[str], layout: Mapping[str, str], mech: str
) -> Array:
    """``(n, 3)`` mm: what ``model`` leaves at each shot ``p_0 : (n, 3)`` (Φ_0) of a link session of
    ``mech``: shot k is of nest ``nests[k]``, on link ``layout[nests[k]]``, at the commanded ``q[k]``."""
    frames = link_frames(model, np.asarray(q, dtype=float), mech)
    links = np.array([layout[n] for n in nests], dtype=object)
    o, R = np.zeros((len(links), 3)), np.zeros((len(links), 3, 3))
    for link in dict.fromkeys(links.tolist()):
        rows = links == link
        o[rows], R[rows] = frames[link][0][rows], frames[link][1][rows]
    return nest_residuals(p_0, o, R, nests)


def link_lack_rows(
    model: Model, session: str, mech: str, p_0: Array, q: Array, nests: Sequence[str], layout: Mapping[str, str]
) -> list[tuple]:
    """The lack-of-fit rows (:data:`calib.identify.lack_of_fit.COLUMNS`) of one link session: the
    length of what the model leaves at each shot against each proximal joint's commanded angle
    (``<session> vs q2`` …: ``value`` without the maps, ``residual`` with them, mm), and one
    summary (``<session>``: the RMS of the components, before and after).

    ``p_0 : (n, 3)`` the session's shots in Φ_0 (registered, the outliers of its circle fits left
    out); ``q : (n, 6)`` their commanded joints; ``nests : (n,)`` which nest each shot is of;
    ``layout``: nest -> its link (campaign.yaml's ``nests.<mech>``).
    """
    p_0, q = np.asarray(p_0, dtype=float), np.asarray(q, dtype=float)
    after = link_residuals(model, p_0, q, nests, layout, mech)
    before = after if model.maps.empty else link_residuals(model.with_maps(ErrorMaps()), p_0, q, nests, layout, mech)
    length_before, length_after = np.linalg.norm(before, axis=1), np.linalg.norm(after, axis=1)
    rows: list[tuple] = []
    for column in PROXIMAL[mech]:
        joint = f"q{column + 1}"
        rows += [
            (f"{session} vs {joint}", "data", float(x), float(b), float(r), np.nan, "mm", "deg")
            for x, b, r in zip(q[:, column], length_before, length_after)
        ]
    rms = lambda r: float(np.sqrt(np.mean(np.square(r)))) if len(r) else float("nan")  # noqa: E731
    rows.append((session, "summary", np.nan, rms(before), rms(after), np.nan, "mm", ""))
    return rows
