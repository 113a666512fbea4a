"""Imported by the fork server of the stage processes (:data:`calib.runtime.runner.PRELOAD`), last.

Every forked stage process starts with the server's memory, so what the server computed once
no stage process computes again: the campaign schema, checked (~0.1 s), the code version
(``git describe``) and the artifact kinds. Each would otherwise be paid by every job. (The
report's own, its templates compiled and plotly's figure classes imported, is
:mod:`calib.report.preload`, which the server imports by name after this one: nothing of the
runtime imports the report.)
"""

from calib import artifact, schemas
from calib.campaign import schema

schema._schema()
artifact.code_version()
schemas.kinds()
