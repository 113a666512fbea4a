"""ISO 9283 and the programs: the metrics, the assessment of measured runs, their uncertainty,
the acceptance decision, and the controller programs computed with a model.

- :mod:`calib.iso.metrics`: the test box, the cycle path, APA / RP / RPA / vAP.
- :mod:`calib.iso.assess`: measured ISO sessions in the world frame, assessed.
- :mod:`calib.iso.acceptance`: the limits and the decision rule (the verdict).
- :mod:`calib.iso.program`: the ISO path and any list of targets as programs of a model.
"""
