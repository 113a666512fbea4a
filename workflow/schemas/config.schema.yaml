$schema: "https://json-schema.org/draft/2020-12/schema"
title: MedRUE workflow configuration (config/config.yaml)
description: >
  Settings of the workflow itself. Everything about a measurement campaign is in its
  campaign.yaml (workflow/schemas/campaign.schema.yaml). Each `default:` here is the one
  owner of that default: the Snakefile's validate() fills a key config/config.yaml leaves
  out, and calib.settings reads min_arc_deg, max_fit_rms and max_chi2 from this file for the
  library's own defaults (calib.identify).
type: object
additionalProperties: false
properties:
  raw_dir:
    description: Folder whose sub-folders with a campaign.yaml are the campaigns to process.
    type: string
    minLength: 1
    default: raw
  campaign:
    description: >
      One campaign folder to process instead of everything under raw_dir (empty: all).
      Relative paths are relative to the working directory.
    type: string
    default: ""
  campaign_jobs:
    description: >
      How a run plans its campaigns. `stages`: every stage of every campaign is a job of the
      run. `campaigns`: each campaign is one job, which runs that campaign's stages in a
      Snakemake run of its own (same folders, same caching), so that planning a fleet costs
      little per campaign. `auto`: `campaigns` from 11 campaigns on, else `stages`; a run of
      one folder (`campaign`) always plans its stages. docs/FLEET.md.
    type: string
    enum: [auto, stages, campaigns]
    default: auto
  replace_results:
    description: >
      The name of a campaign whose results/<name>/ were made from another campaign folder with
      the same `name:` (or from this one before it was moved): the run removes results/<name>/,
      reports/<name>/ and logs/<name>/ and makes them again from its own folder (empty: none;
      without it such a run stops before any job). Does nothing while the folders agree.
    type: string
    pattern: "^([A-Za-z0-9][A-Za-z0-9._-]*)?$"
    default: ""
  min_arc_deg:
    description: Shortest arc (degrees) a nest must trace for its circle fit to be accepted.
    type: number
    exclusiveMinimum: 0
    maximum: 360
    default: 20.0
  max_fit_rms:
    description: Largest RMS (mm) of a circle fit; a larger one stops the run naming session and nest.
    type: number
    exclusiveMinimum: 0
    default: 0.25
  max_chi2:
    description: Largest chi-square (2 dof) of one joint-point estimate against the combined point.
    type: number
    exclusiveMinimum: 0
    default: 40.0
  error_maps:
    description: >
      Identify the robot's errors outside its 37 parameters (the joints' transmission errors
      from the sweeps, the carriage's path along the guide in the end-effector refinement) and
      use them wherever the model is (docs/MODEL.md, "Error maps"). false: the 37 parameters
      alone, as before.
    type: boolean
    default: true
  plausible:
    description: >
      How far (mm, deg) an identified parameter may be from the nominal model before the run
      stops as implausible (a wrong targets.world order, a mirrored frame, wrong units). Keys
      <group>_<unit>; any left out keep the default: given here, the one place it is written.
    type: object
    additionalProperties: false
    properties:
      world_mm: {type: number, exclusiveMinimum: 0, default: 100.0}
      world_deg: {type: number, exclusiveMinimum: 0, default: 10.0}
      offsets_deg: {type: number, exclusiveMinimum: 0, default: 5.0}
      assembly_mm: {type: number, exclusiveMinimum: 0, default: 20.0}
      assembly_deg: {type: number, exclusiveMinimum: 0, default: 5.0}
      lengths_mm: {type: number, exclusiveMinimum: 0, default: 10.0}
      tool_mm: {type: number, exclusiveMinimum: 0, default: 10.0}
      tool_deg: {type: number, exclusiveMinimum: 0, default: 5.0}
      backlash_mm: {type: number, exclusiveMinimum: 0, default: 1.0}
    default: {}
