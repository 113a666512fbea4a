# Settings of the workflow (checked against workflow/schemas/config.schema.yaml).
# Campaign settings (nests, targets, units, the ISO box …) live in each campaign.yaml.

# Folder whose sub-folders with a campaign.yaml are processed by `snakemake --cores all`.
raw_dir: raw

# Process this one campaign folder instead (anywhere on disk):
#   snakemake --cores all --config campaign=/path/to/folder
campaign: ""

# Shortest arc (degrees) a nest must trace for its circle fit to be accepted.
min_arc_deg: 20.0

# Largest RMS (mm) of a circle fit: above it the nest does not trace a circle about its joint
# (listed under the wrong link? a link that slipped?) and the run stops.
max_fit_rms: 0.25

# Largest squared Mahalanobis distance (2 dof) of one estimate of a joint point from the
# combined point: above it the estimates disagree far beyond their uncertainties.
max_chi2: 40.0

# How far an identified parameter may be from the nominal model before the run stops as
# implausible, per group and unit (defaults: world 100 mm / 10 deg, joint offsets 5 deg,
# assembly 20 mm / 5 deg, link lengths 10 mm, tool 10 mm / 5 deg, backlash 1 mm), e.g.
#   plausible: {lengths_mm: 20.0}
plausible: {}
