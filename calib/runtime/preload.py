"""Imported by the fork server of the stage processes (:data:`calib.runtime.runner.PRELOAD`), last.

Every forked stage process starts with the server's memory, so what the server computed once
no stage process computes again: the campaign schema, checked (~0.1 s), the code version
(``git describe``) and the artifact kinds, the report's templates compiled, and plotly's
figure classes imported (it imports each on first use). Each would otherwise be paid by every
job.
"""

from calib import artifact, schemas
from calib.campaign import schema
from calib.report.formatting import warm_up

schema._schema()
artifact.code_version()
schemas.kinds()
warm_up()
