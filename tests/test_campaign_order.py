"""A controller log's rows in the visiting order, judged by the tracker's times
(calib.campaign.order): a log sorted or shuffled after the run is refused naming its line; a
pose re-shot at the end is not."""

from __future__ import annotations

import shutil

import numpy as np
import pandas as pd
import pytest
from hypothesis import given
from hypothesis import strategies as st

from calib.campaign import CampaignError, read_campaign
from calib.campaign.errors import _Problems
from calib.campaign.order import check_visiting_order, in_order
from tests.support.paths import FIXTURE

START = pd.Timestamp("2026-11-02T12:00:00")


def longest_by_hand(t: list[float]) -> int:
    """The length of the longest non-decreasing subsequence, by the O(n²) recurrence."""
    best = [1] * len(t)
    for i in range(len(t)):
        for j in range(i):
            if t[j] <= t[i]:
                best[i] = max(best[i], best[j] + 1)
    return max(best, default=0)


@given(st.lists(st.integers(0, 20), max_size=40))
def test_in_order_is_a_longest_non_decreasing_subsequence(values: list[int]) -> None:
    t = np.array(values, dtype=float)
    keep = in_order(t)
    assert np.all(np.diff(t[keep]) >= 0)
    assert int(keep.sum()) == longest_by_hand(values)


def shots(order: list[int], lines: list[int] | None = None) -> pd.DataFrame:
    """Two shots per pose, the poses shot in ``order`` (4 s a shot), each at its log line."""
    rows = []
    for k, pose in enumerate(order):
        for nest in range(2):
            rows.append((pose, (lines or order)[k] + 1, (START + pd.Timedelta(seconds=8 * k + 4 * nest)).isoformat()))
    return pd.DataFrame(rows, columns=["pose", "log_line", "time"])


def problems_of(table: pd.DataFrame) -> list[str]:
    problems = _Problems()
    check_visiting_order("tool/ee1.robot.csv", "tool/ee1.tracker.csv", table, problems)
    return problems.messages


def test_a_log_in_the_visiting_order_passes() -> None:
    assert problems_of(shots(list(range(1, 41)))) == []


def test_a_pose_shot_again_at_the_end_passes() -> None:
    # pose 7's shots were lost and taken again after pose 40: its first shot is the last
    order = [p for p in range(1, 41) if p != 7] + [7]
    assert problems_of(shots(order)) == []


@pytest.mark.parametrize("seed", range(5))
def test_a_shuffled_log_is_refused_naming_its_first_pose_out_of_order(seed: int) -> None:
    # the robot visited the poses 1 … 40; the log lists them in another order
    rng = np.random.default_rng(seed)
    lines = rng.permutation(40) + 1  # pose p's line in the log
    messages = problems_of(shots(list(range(1, 41)), list(lines)))
    assert len(messages) == 1
    assert messages[0].startswith("tool/ee1.robot.csv line ")
    assert (
        "the rows are not in the order the poses were shot: by the tracker's times (tool/ee1.tracker.csv), "
        in (messages[0])
    )


def test_the_message_by_hand() -> None:
    # the log lists the poses visited 1 … 12 as 1, 2, 3, 12, 11, …, 4: the longest run forward in time is
    # 1, 2, 3, 4 (the last row), so 12 … 5 are out of order, the first of them on the log's 4th row
    order = list(range(1, 13))
    lines = [1, 2, 3, 12, 11, 10, 9, 8, 7, 6, 5, 4]  # pose p's line (less the header)
    assert problems_of(shots(order, lines)) == [
        "tool/ee1.robot.csv line 5: the rows are not in the order the poses were shot: by the tracker's times "
        "(tool/ee1.tracker.csv), 8 of 12 poses are out of it, the first here (pose 12). Was the log sorted or "
        "merged after the run? Its rows must stay in the order the robot visited the poses"
    ]


def test_without_every_time_or_with_few_poses_nothing_is_judged() -> None:
    backwards = list(range(12, 0, -1))
    table = shots(list(range(1, 13)), backwards)
    assert problems_of(table.assign(time=table["time"].where(table.index != 3, ""))) == []
    assert problems_of(shots(list(range(1, 10)), list(range(9, 0, -1)))) == []  # 9 poses
    assert problems_of(table) != []


def test_only_the_sessions_whose_order_is_read_are_judged(tmp_path) -> None:
    # a sweep's log reversed and the ISO run's sorted by point lose nothing (the ISO pairs go by
    # pose number): read as they are; the tool session's reversed is refused
    folder = tmp_path / "c"
    shutil.copytree(FIXTURE, folder)

    def reorder(key: str, order) -> None:
        path = folder / f"{key}.robot.csv"
        table = pd.read_csv(path, dtype=str)
        path.write_text(order(table).to_csv(index=False))

    reorder("joints/m1_q2", lambda t: t.iloc[::-1])
    reorder("iso/nominal/s01", lambda t: t.sort_values("point", kind="stable"))
    read_campaign(folder)
    reorder("tool/ee1", lambda t: t.iloc[::-1])
    with pytest.raises(CampaignError, match=r"^tool/ee1\.robot\.csv line 2: the rows are not in the order the poses"):
        read_campaign(folder)
