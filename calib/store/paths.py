"""The layout of the results, reports and logs folders: every path the workflow writes.

Light on purpose (the workflow reads it when it reads its rules, at every start).
"""

from __future__ import annotations

import hashlib
import re

__all__ = ["CAMPAIGN_RECORD", "MAX_SLUG", "RUN_RECORD", "serial_slug"]

#: results/<name>/CAMPAIGN_RECORD holds the campaign folder those results are made from
CAMPAIGN_RECORD = "campaign_folder.txt"
#: a campaign job's record (a run of many campaigns, one job each), relative to results/<c>/
RUN_RECORD = "campaign_run.json"

#: longest serial kept as it is in a file name; longer ones are cut and hashed
MAX_SLUG = 64
_SAFE = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")
_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")
#: hex digits of the hash that keeps two sanitised serials apart
_HASH_DIGITS = 8


def serial_slug(serial: str) -> str:
    """The file name of robot ``serial`` (``robot_serial`` is free text).

    A serial that is already a safe name (letters, digits, ``.``, ``_``, ``-``, not starting
    with a dot or dash, at most :data:`MAX_SLUG` characters) is kept; any other has each run
    of other characters replaced by ``_``, is cut to :data:`MAX_SLUG` and gets ``-`` and the
    first 8 hex digits of its SHA-256, so that two serials never share a file.

    >>> serial_slug("MR-0001")
    'MR-0001'
    >>> serial_slug("MR 0001")
    'MR_0001-e42262a4'
    """
    if len(serial) <= MAX_SLUG and _SAFE.fullmatch(serial):
        return serial
    digest = hashlib.sha256(serial.encode("utf-8")).hexdigest()[:_HASH_DIGITS]
    safe = _UNSAFE.sub("_", serial).strip("._-")[:MAX_SLUG] or "robot"
    return f"{safe}-{digest}"
