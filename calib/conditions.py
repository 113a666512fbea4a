"""Environmental conditions written by the tracker software in its export's comment lines.

Tracker exports carry the air temperature, pressure and humidity the tracker's weather station
read, in comment lines such as ``# air temperature 20.0 C, pressure 1013 hPa``. They are not
needed by the method (the tracker compensates the wavelength itself) but a certificate states
them. Units are converted to °C, hPa and % here and only here.

>>> parse_conditions(["# air temperature 20.0 C, pressure 1013 hPa"])
Conditions(temperature_C=20.0, pressure_hPa=1013.0, humidity_pct=None)
>>> parse_conditions(["# Temp: 68.0 °F; Humidity 45 %RH; pressure 1.013 bar"])
Conditions(temperature_C=20.0, pressure_hPa=1013.0, humidity_pct=45.0)
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

__all__ = ["Conditions", "combine", "parse_conditions", "read_conditions"]

_NUMBER = r"([+-]?\d+(?:[.,]\d+)?)"
_TEMPERATURE = re.compile(
    r"\b(?:air\s+)?temp(?:erature)?\b[^0-9+-]{0,12}" + _NUMBER + r"\s*(°|º|deg|degrees)?\s*([CFK])\b", re.I
)
_PRESSURE = re.compile(
    r"\b(?:air\s+)?press(?:ure)?\b[^0-9+-]{0,12}" + _NUMBER + r"\s*(hPa|mbar|kPa|Pa|bar|mmHg|inHg)\b", re.I
)
_HUMIDITY = re.compile(r"\b(?:relative\s+)?humidity\b[^0-9+-]{0,12}" + _NUMBER + r"\s*%", re.I)
#: to hPa
_PRESSURE_UNITS = {"hpa": 1.0, "mbar": 1.0, "kpa": 10.0, "pa": 0.01, "bar": 1000.0, "mmhg": 1.333224, "inhg": 33.86389}
#: how many comment lines at the top of an export are read (the header; a comment further down
#: is a note about a shot, not the instrument's state)
HEADER_LINES = 50


@dataclass(frozen=True)
class Conditions:
    """Air temperature (°C), pressure (hPa) and relative humidity (%); None where not given."""

    temperature_C: float | None = None
    pressure_hPa: float | None = None
    humidity_pct: float | None = None

    def as_dict(self) -> dict[str, float | None]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, float | None]) -> Conditions:
        return cls(**{k: (None if data.get(k) is None else float(data[k])) for k in cls.__dataclass_fields__})  # type: ignore[arg-type]

    def __bool__(self) -> bool:
        return any(v is not None for v in asdict(self).values())


def _number(text: str) -> float:
    return float(text.replace(",", "."))


def _temperature_C(value: float, unit: str) -> float:
    unit = unit.upper()
    if unit == "F":
        return round((value - 32.0) * 5.0 / 9.0, 6)
    if unit == "K":
        return round(value - 273.15, 6)
    return value


def parse_conditions(lines: Iterable[str]) -> Conditions:
    """The conditions named in ``lines`` (comment lines; the first value of each kind wins)."""
    found: dict[str, float] = {}
    for line in lines:
        if "temperature_C" not in found and (m := _TEMPERATURE.search(line)):
            found["temperature_C"] = _temperature_C(_number(m.group(1)), m.group(3))
        if "pressure_hPa" not in found and (m := _PRESSURE.search(line)):
            found["pressure_hPa"] = round(_number(m.group(1)) * _PRESSURE_UNITS[m.group(2).lower()], 6)
        if "humidity_pct" not in found and (m := _HUMIDITY.search(line)):
            found["humidity_pct"] = _number(m.group(1))
    return Conditions(**found)


def read_conditions(path: str | Path) -> Conditions:
    """The conditions in the comment lines of a tracker export's header (Latin-1 tolerant)."""
    comments = []
    with open(path, "rb") as f:
        for _, raw in zip(range(HEADER_LINES), f):
            try:
                text = raw.decode("utf-8").strip()
            except UnicodeDecodeError:  # Windows tracker software writes °C in Latin-1
                text = raw.decode("latin-1").strip()
            if text.startswith("#"):
                comments.append(text)
            elif text:
                break  # the column header: the comments above it are the export's header
    return parse_conditions(comments)


def combine(per_session: Sequence[Conditions]) -> dict[str, tuple[float, float] | None]:
    """``{quantity: (min, max)}`` over the sessions that give it (None if none does)."""
    out: dict[str, tuple[float, float] | None] = {}
    for name in Conditions.__dataclass_fields__:
        values = [getattr(c, name) for c in per_session if getattr(c, name) is not None]
        out[name] = (min(values), max(values)) if values else None
    return out
