# campaign.yaml of a measurement campaign folder (the campaign format, docs/CAMPAIGN.md).
# Defaults are given with `default:` so that snakemake's validate(..., set_default=True)
# fills them the same way as calib.campaign.load_config does.
$schema: "https://json-schema.org/draft/2020-12/schema"
title: MedRUE measurement campaign
type: object
additionalProperties: false
required: [robot, model, smr_diameter, targets, nests]
properties:
  name:
    description: Campaign name; defaults to the folder's name (filled by load_config).
    type: string
    minLength: 1
  robot:
    description: Robot name; must match the model file's `robot`.
    type: string
    minLength: 1
  robot_serial:
    description: >-
      Serial of the physical robot measured (text, e.g. "MR-0001"); campaigns with the same
      serial make that robot's history. No default: absent when not given.
    type: string
    minLength: 1
  model:
    description: >-
      Nominal model file of this robot, path relative to campaign.yaml and inside the
      campaign folder (no absolute path, no '..', no symbolic link): the folder is
      self-contained. It may be in a sub-folder of its own (models/nominal.yaml).
    type: string
    minLength: 1
  units:
    description: Units of the raw files (tracker exports and controller logs).
    type: object
    additionalProperties: false
    default: {length: mm, angle: deg}
    properties:
      length: {enum: [mm, m, in], default: mm}
      angle: {enum: [deg, rad], default: deg}
  smr_diameter:
    description: SMR ball diameter, in units.length.
    type: number
    exclusiveMinimum: 0
  tracker:
    description: >-
      The instrument: make, model and serial (free text, shown in the report), its calibration
      certificate and when its calibration is due, and its maximum permissible error.
    type: object
    additionalProperties: false
    properties:
      make: {type: string}
      model: {type: string}
      serial: {type: string}
      certificate:
        description: Number of the tracker's calibration certificate (free text).
        type: string
        minLength: 1
      calibration_due:
        description: Date the tracker's calibration is due, YYYY-MM-DD.
        type: string
        pattern: "^[0-9]{4}-[0-9]{2}-[0-9]{2}$"
      mpe:
        description: >-
          The tracker's maximum permissible error of a point, ±(a + b·d) with d its distance
          from the tracker, as its data sheet and certificate state it (k = 2): a in µm, b in
          µm per m. Without it the uncertainty budget uses calib.limits.DEFAULT_TRACKER_MPE
          (±(15 µm + 6 µm/m)) and the report says so.
        type: object
        additionalProperties: false
        required: [a_um, b_um_per_m]
        properties:
          a_um: {type: number, minimum: 0}
          b_um_per_m: {type: number, minimum: 0}
  certificate:
    description: >-
      Who and where, printed on the certificate page (free text, each optional; a field not
      given is left blank for the hand to fill in).
    type: object
    additionalProperties: false
    properties:
      customer: {type: string, minLength: 1}
      location: {type: string, minLength: 1}
      operator: {type: string, minLength: 1}
      approver: {type: string, minLength: 1}
  tracker_export:
    description: Field delimiter and decimal mark of the *.tracker.csv files.
    type: object
    additionalProperties: false
    default: {delimiter: ",", decimal: "."}
    properties:
      delimiter: {type: string, minLength: 1, maxLength: 1, default: ","}
      decimal: {enum: [".", ","], default: "."}
  targets:
    description: Target names used in the tracker exports.
    type: object
    additionalProperties: false
    required: [world, plate, origin, base, tool]
    properties:
      world:
        description: The three world nests, in the order PW1, PW2, PW3 of docs/MODEL.md.
        type: array
        items: {$ref: "#/$defs/target"}
        minItems: 3
        maxItems: 3
        uniqueItems: true
      plate:
        description: Glob matching the bottom-plate spot names (e.g. "PLATE*").
        $ref: "#/$defs/target"
      origin: {$ref: "#/$defs/target"}
      base: {$ref: "#/$defs/target"}
      tool: {$ref: "#/$defs/target"}
  nests:
    description: Which link each nest is fixed to, per mechanism, nests in frame order.
    type: object
    additionalProperties: false
    minProperties: 1
    properties:
      m1:
        type: object
        additionalProperties: false
        minProperties: 1
        properties:
          L11: {$ref: "#/$defs/nest_list"}
          L12: {$ref: "#/$defs/nest_list"}
          L13: {$ref: "#/$defs/nest_list"}
          L14: {$ref: "#/$defs/nest_list"}
      m2:
        type: object
        additionalProperties: false
        minProperties: 1
        properties:
          L21: {$ref: "#/$defs/nest_list"}
          L22: {$ref: "#/$defs/nest_list"}
          L23: {$ref: "#/$defs/nest_list"}
          L24: {$ref: "#/$defs/nest_list"}
  iso:
    description: The ISO 9283 test box in the world frame (units.length).
    type: object
    additionalProperties: false
    required: [centre, half_size]
    properties:
      centre:
        type: array
        items: {type: number}
        minItems: 3
        maxItems: 3
      half_size:
        type: array
        items: {type: number, exclusiveMinimum: 0}
        minItems: 3
        maxItems: 3
      cycles: {type: integer, minimum: 1, default: 30}
      gamma:
        description: Tool roll of the ISO path, degrees (whatever units.angle says).
        type: number
        default: 180.0
  acceptance:
    description: >-
      Acceptance limits of the after-calibration ISO 9283 figures, in mm (whatever
      units.length says): the largest APA, RPA and RP over P1 … P9. A limit not given is
      calib.acceptance.DEFAULT_LIMITS' (0.05 mm each).
    type: object
    additionalProperties: false
    default: {}
    properties:
      max_APA: {type: number, exclusiveMinimum: 0}
      max_RPA: {type: number, exclusiveMinimum: 0}
      max_RP: {type: number, exclusiveMinimum: 0}
      rule:
        description: >-
          The decision rule (ILAC-G8): `guarded` (the default) passes a figure only where its
          value plus its expanded uncertainty U is within the limit, fails it where its value
          minus U is over the limit, and calls it inconclusive otherwise; `simple` compares the
          value alone with the limit (no guard band).
        enum: [guarded, simple]
$defs:
  target:
    type: string
    minLength: 1
    pattern: "^\\S+$"
  nest_list:
    type: array
    items: {$ref: "#/$defs/target"}
    minItems: 1
    uniqueItems: true
