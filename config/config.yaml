# Settings of the workflow (checked against workflow/schemas/config.schema.yaml).
# Campaign settings (nests, targets, units, the ISO box …) live in each campaign.yaml.

# Folder whose sub-folders with a campaign.yaml are processed by `snakemake --cores all`.
raw_dir: raw

# Process this one campaign folder instead (anywhere on disk):
#   snakemake --cores all --config campaign=/path/to/folder
campaign: ""

# results/<name>/ holds what one campaign folder made. A run of another folder with the same
# `name:` (or of the same folder moved elsewhere) stops before any job, naming both; to make
# the results of that name again from the folder of this run (removing results/<name>/,
# reports/<name>/ and logs/<name>/), name it here or for one run:
#   snakemake --cores all --config campaign=/path/to/folder replace_results=<name>
replace_results: ""

# The fit limits below are left out on purpose: their defaults live in one place, the
# `default:` of each key in workflow/schemas/config.schema.yaml, which the Snakefile's
# validate() fills in (and calib.settings reads for the library's own defaults). To change
# one for every run, uncomment it with the value wanted; for one run, e.g.
#   snakemake --cores all --config max_fit_rms=0.3

# Shortest arc (degrees) a nest must trace for its circle fit to be accepted, e.g.
# min_arc_deg: 30.0

# Largest RMS (mm) of a circle fit: above it the nest does not trace a circle about its joint
# (listed under the wrong link? a link that slipped?) and the run stops, e.g.
# max_fit_rms: 0.3

# Largest squared Mahalanobis distance (2 dof) of one estimate of a joint point from the
# combined point: above it the estimates disagree far beyond their uncertainties, e.g.
# max_chi2: 60.0

# The robot's errors outside its 37 parameters (docs/MODEL.md, "Error maps"): the joints'
# transmission errors and the carriage's path along the guide, identified and used wherever
# the model is; `false` calibrates the 37 parameters alone, e.g.
# error_maps: false

# How far an identified parameter may be from the nominal model before the run stops as
# implausible, per group and unit (each key's default is in workflow/schemas/config.schema.yaml,
# `plausible`), e.g.
#   plausible: {lengths_mm: 20.0}
plausible: {}

# How a run plans its campaigns: `stages` (every stage of every campaign a job of the run),
# `campaigns` (each campaign one job, which runs its stages in a Snakemake run of its own),
# or `auto`: `campaigns` from 11 campaigns on (docs/FLEET.md, "One job per campaign"), e.g.
#   snakemake --cores all --config campaign_jobs=stages
# campaign_jobs: auto
