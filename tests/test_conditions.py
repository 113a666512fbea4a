"""Environmental conditions from the comment lines of tracker exports."""

from __future__ import annotations

from pathlib import Path

import pytest

from calib.conditions import Conditions, combine, parse_conditions, read_conditions


@pytest.mark.parametrize(
    ("line", "expected"),
    [
        ("# air temperature 20.0 C, pressure 1013 hPa", Conditions(20.0, 1013.0, None)),
        ("# Temperature: 21,5 °C; Pressure: 1002.3 mbar; Humidity: 40 %", Conditions(21.5, 1002.3, 40.0)),
        ("# temp 68 F  press 101.3 kPa  relative humidity 55.5 %RH", Conditions(20.0, 1013.0, 55.5)),
        ("# air temp 293.15 K, pressure 0.9 bar", Conditions(20.0, 900.0, None)),
        ("# pressure 760 mmHg", Conditions(None, 1013.25024, None)),
        ("# instrument: FARO ION, serial 12345", Conditions()),
        ("# temperature sensor failed", Conditions()),
    ],
)
def test_parse_conditions(line: str, expected: Conditions) -> None:
    got = parse_conditions([line])
    for name in ("temperature_C", "pressure_hPa", "humidity_pct"):
        want = getattr(expected, name)
        assert getattr(got, name) == (pytest.approx(want, abs=1e-6) if want is not None else None), name


def test_the_first_value_of_each_kind_wins() -> None:
    got = parse_conditions(["# air temperature 20.0 C", "# air temperature 25.0 C, humidity 30 %"])
    assert got == Conditions(20.0, None, 30.0)


def test_read_conditions_reads_only_the_header_and_latin1(tmp_path: Path) -> None:
    path = tmp_path / "a.tracker.csv"
    path.write_bytes(
        b"# Laser tracker export\n# air temperature 19.5 \xb0C, pressure 1009 hPa\n"
        b"pose,target,x,y,z\n1,N1,0,0,0\n# humidity 50 %\n"
    )
    assert read_conditions(path) == Conditions(19.5, 1009.0, None)


def test_fixture_header() -> None:
    root = Path(__file__).resolve().parents[1]
    assert read_conditions(root / "raw" / "fixture" / "world" / "nests.tracker.csv") == Conditions(20.0, 1013.0, None)


def test_combine_gives_the_range_over_sessions() -> None:
    ranges = combine([Conditions(20.0, 1013.0), Conditions(20.4, None, 45.0), Conditions()])
    assert ranges == {"temperature_C": (20.0, 20.4), "pressure_hPa": (1013.0, 1013.0), "humidity_pct": (45.0, 45.0)}
    assert combine([]) == {"temperature_C": None, "pressure_hPa": None, "humidity_pct": None}


def test_round_trip_through_a_dict() -> None:
    c = Conditions(20.0, None, 33.0)
    assert Conditions.from_dict(c.as_dict()) == c
    assert not Conditions() and c


def test_the_report_states_the_conditions_over_the_sessions() -> None:
    from calib.report.html import conditions_text

    def ingest(**c):
        return {"stage": "ingest", "params": {"conditions": Conditions(**c).as_dict()}}

    records = [ingest(temperature_C=20.0, pressure_hPa=1013.0), ingest(temperature_C=20.4, humidity_pct=45.0)]
    assert conditions_text(records) == "20.0–20.4 °C, 1013 hPa, 45 % RH"
    assert conditions_text([ingest(temperature_C=20.0, pressure_hPa=1013.0)] * 3) == "20.0 °C, 1013 hPa"
    assert conditions_text([ingest(), {"stage": "world", "params": {}}]) is None
