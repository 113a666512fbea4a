"""The workflow's stages: one function per stage, from artifact paths to artifact paths.

Each function reads its inputs (raw campaign files or earlier artifacts), calls the calib
functions that do the work, and writes its outputs with :mod:`calib.artifact` (Parquet with
provenance, atomic). They know nothing about Snakemake: ``workflow/scripts/*.py`` only
unpack ``snakemake.input/output/params/log`` and call one of them, and they can be called
from Python just as well.

Every stage takes ``log=`` (:func:`calib.runtime.stage_log.stage`): the stage's progress
goes to that file, and a problem with its input stops it with one clean message. The workflow
runs each rule's script in its own process or a forked one (:func:`calib.runtime.runner.run_script`).

==================  ==========================================================  =========================
stage               writes                                                      from
==================  ==========================================================  =========================
:func:`ingest`      ``results/<c>/ingest/<key>.parquet``                        the session's raw files
:func:`world`       ``results/<c>/world.parquet``                               world/* ingested
:func:`axes`        ``results/<c>/axes/<key>.parquet`` + ``.residuals.parquet``  one sweep or link session
:func:`joints`      ``results/<c>/joints/<m>.parquet`` + ``.estimates.parquet``  world + that m's axes
:func:`quality`     ``results/<c>/fit_quality.parquet``                          every axes table + joints
:func:`offsets`     ``results/<c>/offsets/<m>.parquet``                         joints of m
:func:`assembly`    ``results/<c>/assembly/<m>.parquet``                        joints of m
:func:`lengths`     ``results/<c>/lengths/<m>.parquet``                         joints of m
:func:`endeffector` ``results/<c>/endeffector/*.parquet``                       world + joints + tool/*
:func:`model`       ``results/<c>/model/{calibrated.yaml,parameters.parquet}``  world + groups 2–6
:func:`iso_program` ``results/<c>/model/iso_program_calibrated.csv``            calibrated.yaml
:func:`iso`         ``results/<c>/iso/<model>{,.shots,.directions}.parquet``     world + iso/<model>/*
:func:`uncertainty` ``results/<c>/uncertainty/{budget,map}.parquet``            model + end effector + sweeps + ISO
:func:`verdict`     ``results/<c>/verdict.parquet``                             iso/calibrated + its program
:func:`validation`  ``results/<c>/validation.parquet``                          validate/* + model + budget
==================  ==========================================================  =========================

The report and the recording (``reports/<c>/report.html``, ``campaign.rrd``) are views: their
stages are :mod:`calib.report.stages`.
"""

from calib.stages.direct import assembly, axes, ingest, joints, lengths, offsets, quality, world
from calib.stages.iso import iso, verdict
from calib.stages.tool import endeffector, iso_program, model
from calib.stages.uncertainty import uncertainty, validation

__all__ = [
    "assembly",
    "axes",
    "endeffector",
    "ingest",
    "iso",
    "iso_program",
    "joints",
    "lengths",
    "model",
    "offsets",
    "quality",
    "uncertainty",
    "validation",
    "verdict",
    "world",
]
