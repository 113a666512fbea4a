"""The snapshot comparison itself: it finds a changed number and tolerates only what it should."""

from __future__ import annotations

import copy
import json

from tests.support import fixture_numbers as fn


def test_the_snapshot_comparison_finds_changes() -> None:
    want = json.loads(fn.SNAPSHOT.read_text())
    assert fn.differences(want, want) == []
    got = copy.deepcopy(want)
    got["parameters"]["l_12"][0] += 5e-9
    got["parameters"]["l_12"][1] *= 1 + 5e-4
    got["iso"]["calibrated"]["P3"]["APA"] += 2e-9
    apa, apa0 = got["iso"]["calibrated"]["P3"]["APA"], want["iso"]["calibrated"]["P3"]["APA"]
    assert fn.differences(got, want) == [
        f"/iso/calibrated/P3/APA: {apa!r} != {apa0!r}",
        f"/parameters/l_12[0]: {got['parameters']['l_12'][0]!r} != {want['parameters']['l_12'][0]!r}",
        f"/parameters/l_12[1]: {got['parameters']['l_12'][1]!r} != {want['parameters']['l_12'][1]!r}",
    ]
    cross = fn.differences(got, want, parameters=fn.CROSS_CPU_TOLERANCE, std_relative=fn.CROSS_CPU_STD)
    assert cross == [fn.differences(got, want)[0]]  # the ISO tables stay at 1e-9
    del got["parameters"]["b_q1"]
    assert any("keys" in d for d in fn.differences(got, want))
