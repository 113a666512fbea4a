"""Imported by the fork server of the stage processes (:data:`calib.runtime.runner.PRELOAD`), by
name: the report's templates compiled and plotly's figure classes imported once, so that no
report or history job pays for them (:func:`calib.report.formatting.warm_up`)."""

from calib.report.formatting import warm_up

warm_up()
