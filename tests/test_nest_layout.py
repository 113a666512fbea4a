"""Nests listed under each other's links are named as swapped (calib.identify.nest_shots).

Every swap of two nests between two links of the fixture's campaign.yaml, checked on every
session that shoots them: the session either says nothing (neither link moves in it, so the
swap cannot be seen there) or names exactly those two nests and links; at least one session
of the mechanism names each swap. The campaign as listed passes everywhere.
"""

from __future__ import annotations

import itertools

import pytest

from calib.campaign import pose_rows, read_campaign
from calib.identify.nest_shots import NestLayoutError, check_nest_layout, nest_shots, rigid_sigma
from tests.support.paths import FIXTURE

CAMPAIGN = read_campaign(FIXTURE)
NESTS = CAMPAIGN.config["nests"]
SESSIONS = {key: pose_rows(df) for key, df in CAMPAIGN.sessions.items() if key.startswith(("joints/", "links/"))}


def _mechanism(key: str) -> str:
    return key.split("/")[1].split("_")[0]


def _swaps(mech: str) -> list[tuple[str, str, str, str]]:
    pairs = [(link, nest) for link, nests in NESTS[mech].items() for nest in nests]
    return [(la, na, lb, nb) for (la, na), (lb, nb) in itertools.combinations(pairs, 2) if la != lb]


def _swapped(mech: str, na: str, nb: str) -> dict[str, list[str]]:
    return {link: [nb if n == na else na if n == nb else n for n in nests] for link, nests in NESTS[mech].items()}


@pytest.mark.parametrize("key", sorted(SESSIONS))
def test_the_campaign_as_listed_passes(key: str) -> None:
    check_nest_layout(SESSIONS[key], NESTS[_mechanism(key)], key, _mechanism(key))


def test_a_rigid_set_has_the_trackers_noise_and_a_mixed_one_millimetres() -> None:
    df = SESSIONS["links/m1"]
    rigid, _ = rigid_sigma(nest_shots(df, ["M1N1", "M1N2", "M1N3"]).pts)
    mixed, _ = rigid_sigma(nest_shots(df, ["M1N1", "M1N2", "M1N5"]).pts)
    assert 0.004 < rigid < 0.010  # the fixture's shot noise is 0.0065 mm per coordinate
    assert mixed > 1.0


@pytest.mark.parametrize("mech", sorted(NESTS))
def test_every_swap_between_links_is_named_by_some_session_and_wrongly_by_none(mech: str) -> None:
    keys = [k for k in SESSIONS if _mechanism(k) == mech]
    for la, na, lb, nb in _swaps(mech):
        named = []
        for key in keys:
            try:
                check_nest_layout(SESSIONS[key], _swapped(mech, na, nb), key, mech)
            except NestLayoutError as exc:
                text = str(exc)
                assert text.startswith(f"{key}.tracker.csv: nests "), text
                said = {text.split("nests ", 1)[1].split(" look swapped")[0]}
                assert said <= {f"{na} and {nb}", f"{nb} and {na}"}, (la, na, lb, nb, text)
                assert f"in campaign.yaml (nests.{mech})" in text
                named.append(key)
        if len(NESTS[mech][la]) >= 3 or len(NESTS[mech][lb]) >= 3:  # a frame's nest: its link's shape breaks
            assert named, f"the swap of {na} ({la}) and {nb} ({lb}) is named by no session of {mech}"
