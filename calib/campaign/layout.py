"""The names of the campaign format (docs/CAMPAIGN.md): its files, folders, session kinds, columns."""

from __future__ import annotations

from calib.kinematics import PROXIMAL
from calib.model import JOINTS

#: The campaign's settings, at the top of the campaign folder.
CONFIG_FILE = "campaign.yaml"
#: the world sessions, by key
WORLD_KEYS = ("world/nests", "world/origin", "world/plate", "world/guide")
#: the session whose tracker frame every other session is registered to
NESTS_KEY = "world/nests"
#: the session of the guide SMR along the travel
GUIDE_KEY = "world/guide"

#: The proximal joints ``(q_a, q_c)`` of each mechanism, by name: the ones a sweep drives.
#: Derived from :data:`calib.kinematics.PROXIMAL` (column indices into q1 … q6), never restated.
PROXIMAL_JOINTS: dict[str, tuple[str, str]] = {
    mechanism: (JOINTS[qa], JOINTS[qc]) for mechanism, (qa, qc) in PROXIMAL.items()
}
#: The sub-folders of ``iso/``: the model the ISO runs were made with.
ISO_MODELS = ("nominal", "calibrated")
#: Session kinds, as in the ``kind`` column.
KINDS = ("nests", "plate", "origin", "guide", "sweep", "link", "tool", "iso", "validate")
# The top-level folders of a campaign, in the order docs/CAMPAIGN.md lists them.
_SESSION_FOLDERS = ("world", "joints", "links", "tool", "iso", "validate")

# The columns an ISO run's controller log has besides pose and q1 … q6.
_ISO_LOG_COLUMNS = ("cycle", "point", "cmd_x", "cmd_y", "cmd_z")
# The columns a validation session's controller log has besides pose and q1 … q6 (the program of
# ``medrue compensate``: its targets; its U column may be kept, and is not read)
_VALIDATE_LOG_COLUMNS = ("cmd_x", "cmd_y", "cmd_z")
_VALIDATE_LOG_OPTIONAL = ("U",)

#: Columns of every session table, in order.
COLUMNS = (
    "session",
    "kind",
    "pose",
    "target",
    "x",
    "y",
    "z",
    "sigma",
    "time",
    "line",
    "reference",
    "log_line",
    *JOINTS,
)
#: Columns of an ``iso`` session table, in order.
ISO_COLUMNS = (*COLUMNS, *_ISO_LOG_COLUMNS)
#: Columns of a ``validate`` session table, in order.
VALIDATE_COLUMNS = (*COLUMNS, *_VALIDATE_LOG_COLUMNS)


def session_columns(kind: str) -> tuple[str, ...]:
    """The columns of a session table of ``kind``."""
    return {"iso": ISO_COLUMNS, "validate": VALIDATE_COLUMNS}.get(kind, COLUMNS)
