# Run the workflow on a SLURM cluster (docs/CLUSTER.md):
#
#   python -m snakemake --workflow-profile profiles/slurm
#
# with snakemake-executor-plugin-slurm installed (docs/CLUSTER.md). As a workflow profile it
# replaces profiles/default, so it repeats that profile's setting first.

# After a kill -9, a power cut or a job killed by SLURM, the outputs left marked incomplete
# are re-made: they are written atomically, so re-running them is always safe.
rerun-incomplete: true

executor: slurm
# SLURM jobs queued or running at once (SLURM schedules them onto the nodes).
jobs: 100

# Job status: with no accounting database (slurmdbd), sacct fails and the plugin would wait
# for ever; squeue knows every job until MinJobAge (300 s by default) after it ends.
# A site with accounting may remove this line: the plugin then picks sacct.
slurm-status-command: squeue
# The plugin first looks 40 s after a submission and then every 10 s: a small workflow
# (the fixture) spends most of its ~2 minutes waiting. One squeue call per second for all
# jobs of the run is a light load; on a crowded site, raise both to 10 or more.
slurm-init-seconds-before-status-checks: 1
seconds-between-status-checks: 1
# On a shared filesystem a job's outputs may show on the submit host some seconds after it
# ends. Waited only when a file is missing, so it costs nothing otherwise.
latency-wait: 60

# One SLURM job per rule job (no `groups:`): the plugin's job step (2.8.0) runs the jobs of
# a group job one after the other, through an srun and a snakemake each, which made the
# fixture slower, not faster. Every SLURM job starts snakemake twice before its rule's
# script (the job step and the job itself, ~180 MB and 2–3 s of CPU each), so on a busy
# site the small rules cost more in queueing than in work.

# Resources of every rule's job. A site sets its account and partition here (or copies this
# folder to profiles/<site>/ and runs with --workflow-profile profiles/<site>). A value
# that is a Python name (say `input`) needs inner quotes: slurm_account: "'input'".
default-resources:
  slurm_account: medrue # any name works on a cluster without accounting (scripts/slurm_cluster.sh)
  slurm_partition: medrue # the partition of scripts/slurm_cluster.sh
  mem_mb: 1000
  runtime: 5 # minutes
  cpus_per_task: 1

# Per rule, from the fixture campaign (raw/fixture, 12 sessions) run through SLURM on
# scripts/slurm_cluster.sh, one SLURM job per rule job, on 2 CPUs with other work running:
# peak memory is the summed RSS of the job's processes (two snakemake processes of ~178 MB
# and the rule's script), time the wall time of the whole SLURM job. The requests allow about
# twice that memory and ten times that time: a real campaign has more shots than the fixture.
# In a group job the memory of the rules that run side by side adds up (two snakemake
# processes fewer than the sum), and so do the runtimes of its rounds.
set-resources:
  # measured: 539 MB, 19.5 s (12 jobs; the script ~180 MB)
  ingest:
    mem_mb: 1000
    runtime: 5
  # measured: 541 MB, 19.5 s (6 jobs)
  axes:
    mem_mb: 1500
    runtime: 10
  # measured: 535 MB, 14.5 s
  world:
    mem_mb: 1500
    runtime: 15
  # measured: 538 MB, 7.2 s
  iso:
    mem_mb: 1000
    runtime: 5
  # measured: 539 MB, 14.8 s (the fit itself 10 s)
  endeffector:
    mem_mb: 1500
    runtime: 15
  # measured: 535 MB, 7.7 s (2 jobs)
  joints:
    mem_mb: 1000
    runtime: 5
  # measured: 533 MB, 9.9 s (2 jobs)
  offsets:
    mem_mb: 1000
    runtime: 5
  # measured: 532 MB, 10.4 s (2 jobs)
  assembly:
    mem_mb: 1000
    runtime: 5
  # measured: 533 MB, 7.6 s (2 jobs)
  lengths:
    mem_mb: 1000
    runtime: 5
  # measured: 534 MB, 7.9 s
  model:
    mem_mb: 1000
    runtime: 5
  # measured: 480 MB, 7.7 s
  iso_program:
    mem_mb: 1000
    runtime: 5
  # measured: 605 MB, 17.5 s (the script 263 MB: the figures)
  report:
    mem_mb: 2000
    runtime: 15
  # measured: 593 MB, 17.0 s (the script 241 MB)
  rerun:
    mem_mb: 2000
    runtime: 15
  # measured: 547 MB, 7.5 s (the campaigns' index page)
  index:
    mem_mb: 1000
    runtime: 5
  # not run on the fixture (it has no robot serial); like index, it reads tables and writes a page
  history:
    mem_mb: 1000
    runtime: 10
  # a whole campaign in one job (campaign_jobs, docs/FLEET.md: fleets of 11 campaigns or more):
  # its own snakemake run of every stage on one core, ~12 s and ~700 MB for the fixture
  # (estimated from the stages above, not measured through SLURM)
  campaign_run:
    mem_mb: 3000
    runtime: 60
# A job re-runs when its inputs are newer than its outputs (mtime), its input files or its
# rule's code changed; its settings are an input file of their own (calib.runtime.settings),
# not Snakemake's params trigger, whose comparison imports pandas in every run (~0.5 s).
rerun-triggers: [mtime, input, code, software-env]
