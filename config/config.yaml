# Settings of the workflow (checked against workflow/schemas/config.schema.yaml).
# Campaign settings (nests, targets, units, the ISO box …) live in each campaign.yaml.

# Folder whose sub-folders with a campaign.yaml are processed by `snakemake --cores all`.
raw_dir: raw

# Process this one campaign folder instead (anywhere on disk):
#   snakemake --cores all --config campaign=/path/to/folder
campaign: ""

# Shortest arc (degrees) a nest must trace for its circle fit to be accepted.
min_arc_deg: 20.0
