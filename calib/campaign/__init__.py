"""Reading a measurement campaign folder (the campaign format, docs/CAMPAIGN.md) into tables.

The campaign folder is written by the people who measure and only ever read here. Every
problem found in it is reported as a :class:`CampaignError` whose message names the file
(relative to the campaign folder), the line where there is one, and what is wrong, so that
the person who measured can fix the file without reading this code. No data file is ever
silently ignored: a file or folder the reader does not know is an error.

Sessions live in the folders ``world/`` (nests, plate, origin, guide), ``joints/``
(sweeps), ``links/`` (link sessions), ``tool/`` (end-effector sessions: the tool SMR at
poses over the working volume) and ``iso/<model>/`` (ISO 9283 runs).

Hostile or broken files
-----------------------
Whatever a file holds, reading it ends in a table or in a :class:`CampaignError`, never in
another exception, and memory stays linear in the size of the files read (bounded by the
limits below). Each limit is checked before the content it guards is read:

==============================  =======================  =====================================
what                            limit                    constant
==============================  =======================  =====================================
campaign.yaml                   1 MB                     :data:`MAX_CONFIG_BYTES`
the model file                  1 MB                     :data:`calib.model.MAX_MODEL_BYTES`
YAML nesting (both files)       20 levels                :data:`calib.model.MAX_YAML_DEPTH`
a tracker / controller CSV      200 MB                   :data:`MAX_DATA_BYTES`
one line of a CSV file          10,000 characters        :data:`MAX_LINE_CHARS`
lines of a CSV file             2,000,000                :data:`MAX_LINES`
a value quoted in a message     200 characters + "…"     :data:`calib.messages.QUOTE_LIMIT`
==============================  =======================  =====================================

* YAML aliases and anchors are refused in campaign.yaml and the model file (an alias bomb
  of 1 KB expands to gigabytes), as are duplicate keys and keys that are not text.
* The campaign folder must be self-contained: a symbolic link anywhere in it (campaign.yaml,
  the model file, a session file, a session folder) is refused, and so is a ``model:`` path
  that leaves the folder (absolute, or with ``..``). The model file may be in a sub-folder
  (``model: models/nominal.yaml``); that one folder is then allowed next to the session
  folders.
* A data file must be a readable regular file (not a folder, FIFO or device), and its header
  and data lines UTF-8 text without control characters (comment lines may hold anything, e.g.
  the °C of a legacy code page: they are skipped): a binary file is reported at its first
  bad line.
* Every message quotes file content through :mod:`calib.messages`: each value capped at 200
  characters, control characters (ESC, CR, NUL, DEL, C1, bidi marks) written as escapes.

Every session but ``world/nests`` may hold *reference shots*: rows of a world nest
(``targets.world``) whose ``pose`` is empty. They are not robot poses; a session table keeps
them with ``reference`` True (see :func:`read_session`), and :func:`pose_rows` /
:func:`reference_rows` are the one way to tell the two apart.

Public API
----------
load_config(folder) -> dict
    ``campaign.yaml``, validated against ``workflow/schemas/campaign.schema.yaml``, defaults filled.
load_campaign_config(folder) -> CampaignConfig
    The same as a frozen, typed object (``CampaignConfig.as_dict()`` gives the mapping back).
discover_sessions(folder) -> list[SessionRef]
    The sessions, found from the file names.
read_session(ref, config) -> pandas.DataFrame
    One session table (columns of ARCHITECTURE.md "Campaign tables"), in mm and degrees.
pose_rows(table), reference_rows(table) -> pandas.DataFrame
    The shots at robot poses (ordinary shots) and the reference shots of a session table.
read_campaign(folder) -> Campaign
    All of the above, plus the nominal model.
check_campaign(folder) -> None
    Every problem of a folder in one run.

Modules
-------
:mod:`~calib.campaign.errors` (:class:`CampaignError`, the problem collector),
:mod:`~calib.campaign.layout` (file, folder, kind and column names),
:mod:`~calib.campaign.units` (the one place a length or angle unit is converted),
:mod:`~calib.campaign.schema` (campaign.yaml against its schema, the messages),
:mod:`~calib.campaign.config` (:func:`load_config`, :class:`CampaignConfig`, the model file),
:mod:`~calib.campaign.discovery` (the sessions from the file names),
:mod:`~calib.campaign.tables` (the CSV files, within their limits),
:mod:`~calib.campaign.sessions` (session tables, :class:`Campaign`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from calib.campaign.config import (
    Acceptance,
    CampaignConfig,
    IsoBox,
    Targets,
    TrackerExport,
    TrackerInfo,
    Units,
    iso_settings,
    load_campaign_config,
    load_config,
    load_nominal,
)
from calib.campaign.discovery import (
    SessionRef,
    discover_sessions,
    key_folder,
    key_iso_model,
    key_joint,
    key_mechanism,
    not_a_campaign,
    session_order,
)
from calib.campaign.errors import CampaignError
from calib.campaign.layout import (
    COLUMNS,
    CONFIG_FILE,
    ISO_COLUMNS,
    KINDS,
    PROXIMAL_JOINTS,
    VALIDATE_COLUMNS,
    session_columns,
)
from calib.campaign.schema import MAX_CONFIG_BYTES, SCHEMA_PATH
from calib.campaign.tables import MAX_DATA_BYTES, MAX_LINE_CHARS, MAX_LINES
from calib.campaign.tables import _parse_float as _parse_float  # (tested on its own)
from calib.campaign.units import ANGLE_TO_DEG, LENGTH_TO_MM, UNITS, smr_radius_mm
from calib.lazy import lazy_names
from calib.model import JOINTS, MAX_MODEL_BYTES, MAX_YAML_DEPTH

__all__ = [
    "ANGLE_TO_DEG",
    "COLUMNS",
    "CONFIG_FILE",
    "ISO_COLUMNS",
    "JOINTS",
    "KINDS",
    "LENGTH_TO_MM",
    "MAX_CONFIG_BYTES",
    "MAX_DATA_BYTES",
    "MAX_LINES",
    "MAX_LINE_CHARS",
    "MAX_MODEL_BYTES",
    "MAX_YAML_DEPTH",
    "PROXIMAL_JOINTS",
    "SCHEMA_PATH",
    "UNITS",
    "VALIDATE_COLUMNS",
    "Acceptance",
    "Campaign",
    "CampaignConfig",
    "CampaignError",
    "IsoBox",
    "SessionRef",
    "Targets",
    "TrackerExport",
    "TrackerInfo",
    "Units",
    "check_campaign",
    "discover_sessions",
    "iso_settings",
    "key_folder",
    "key_iso_model",
    "key_joint",
    "key_mechanism",
    "load_campaign_config",
    "load_config",
    "load_nominal",
    "not_a_campaign",
    "pose_rows",
    "read_campaign",
    "read_session",
    "reference_rows",
    "session_columns",
    "session_order",
    "smr_radius_mm",
]

#: the names of :mod:`calib.campaign.sessions` (pandas), imported when first used: the workflow
#: reads campaign folders' settings when it reads its rules, at every start, and needs no table
_SESSIONS = ("Campaign", "check_campaign", "pose_rows", "read_campaign", "read_session", "reference_rows")

if TYPE_CHECKING:
    from calib.campaign.sessions import Campaign, check_campaign, pose_rows, read_campaign, read_session, reference_rows


__getattr__, __dir__ = lazy_names(__name__, dict.fromkeys(_SESSIONS, "calib.campaign.sessions"))
