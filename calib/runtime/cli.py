"""The ``medrue`` command: the calibration workflow and its tools from any working directory.

The workflow stays the Snakefile (``Snakefile``, ``workflow/``); ``medrue run`` runs Snakemake's
own command line on it (``python -m snakemake --snakefile … --directory <here>``), so every
Snakemake option works after ``--``. The Snakefile, its settings and its profile are found by
:mod:`calib.workflow_files`: the repository checkout calib is imported from, or the copy inside the
installed package.

Sub-commands
------------
medrue run [CAMPAIGN …] [--cores N] [-- snakemake args]
    Calibrate: results/, reports/ and logs/ land in the working directory.
medrue check CAMPAIGN
    Every problem of a campaign folder at once, without running or writing anything.
medrue simulate {campaign,run,fixture,truth} …
    The simulator (``python -m calib.simulate``).
medrue compensate RESULTS TARGETS.csv -o PROGRAM.csv
    Any list of targets as a program of the calibrated robot, with each target's U.
medrue provenance FILE
    The provenance record of an artifact, as JSON.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

from calib import workflow_files
from calib.messages import clean

__all__ = ["main", "snakemake_command"]

PROG = "medrue"

_EPILOG = """\
examples:
  medrue run raw/fixture                 calibrate one campaign folder (all cores)
  medrue run                             every campaign under raw/ of this folder
  medrue run raw/a raw/b --cores 4       two campaigns, one after the other
  medrue run raw/fixture -- -n           what would run, and why (snakemake's dry run)
  medrue check raw/fixture               list every problem of a campaign folder
  medrue compensate results/fixture targets.csv -o program.csv
  medrue simulate truth --seed 3 --out truth.yaml
  medrue provenance results/fixture/world.parquet

Outputs (results/, reports/, logs/) go to the working directory; the campaign folder is only read.
"""


# --------------------------------------------------------------------------------------
# run
# --------------------------------------------------------------------------------------


def snakemake_command(workdir: Path, campaign: str | None, cores: str, extra: list[str]) -> list[str]:
    """The ``python -m snakemake`` command line that processes ``campaign`` (None: every
    campaign under raw/ of ``workdir``) with outputs in ``workdir``."""
    cmd = [
        sys.executable,
        "-m",
        "snakemake",
        "--snakefile",
        str(workflow_files.snakefile()),
        "--directory",
        str(workdir),
        "--workflow-profile",
        str(workflow_files.workflow_profile()),
        "--cores",
        str(cores),
        # one line per stage, errors in full (snakemake_logger_plugin_medrue, installed with calib)
        "--logger",
        "medrue",
    ]
    # The Snakefile reads config/config.yaml of the working directory; a folder without one
    # (anywhere but the repository) gets the workflow's own defaults.
    if not (workdir / "config" / "config.yaml").is_file():
        cmd += ["--configfile", str(workflow_files.configfile())]
    if campaign is not None:
        cmd += ["--config", f"campaign={campaign}"]
    return cmd + list(extra)


def _returncode(code: int) -> int:
    """A subprocess's status as a shell reports it (killed by signal N: 128 + N)."""
    return 128 - code if code < 0 else code


#: the packages the snakemake process must import as this one does
_OWN_PACKAGES = ("calib", "snakemake_logger_plugin_medrue")


def snakemake_environment(environ: dict[str, str] | None = None) -> dict[str, str]:
    """The environment of the snakemake process: ``environ`` (default: this one's) with the
    folders that hold calib and the logger plugin first on ``PYTHONPATH``, where they are not on
    ``sys.path`` already. A plain ``pip install -e .`` serves them through an import hook, which
    Snakemake's plugin search (``pkgutil.iter_modules``, folders only) does not see."""
    env = dict(os.environ if environ is None else environ)
    on_path = {Path(p or ".").resolve() for p in sys.path}
    roots: list[str] = []
    for name in _OWN_PACKAGES:
        spec = importlib.util.find_spec(name)
        if spec is None or spec.origin is None:
            continue
        root = Path(spec.origin).resolve().parents[1]
        if root not in on_path and str(root) not in roots:
            roots.append(str(root))
    if roots:
        env["PYTHONPATH"] = os.pathsep.join([*roots, *filter(None, [env.get("PYTHONPATH")])])
    return env


def _run_snakemake(cmd: list[str], cwd: Path) -> int:
    process = subprocess.Popen(cmd, cwd=cwd, env=snakemake_environment())
    while True:
        try:
            return _returncode(process.wait())
        except KeyboardInterrupt:
            # Ctrl-C reached snakemake too (same process group): let it stop its jobs and
            # clean up, and report its status.
            continue


def cmd_run(args: argparse.Namespace, extra: list[str]) -> int:
    workdir = Path.cwd()
    try:
        workflow_files.workflow_root()
    except FileNotFoundError as exc:
        print(f"{PROG}: {exc}", file=sys.stderr)
        return 1
    # The workflow takes one campaign folder per run (config["campaign"]): several are run
    # one after the other, stopping at the first that fails.
    campaigns = args.campaigns or [None]
    for campaign in campaigns:
        if campaign is not None and len(campaigns) > 1:
            print(f"{PROG}: campaign {clean(campaign, newlines=False)}", file=sys.stderr, flush=True)
        status = _run_snakemake(snakemake_command(workdir, campaign, args.cores, extra), workdir)
        if status != 0:
            return status
    return 0


# --------------------------------------------------------------------------------------
# check
# --------------------------------------------------------------------------------------


def _shown_folder(folder: str) -> str:
    """``folder`` as the workflow names it: relative to the working directory if below it."""
    absolute = Path(os.path.abspath(folder))
    cwd = Path.cwd()
    return absolute.relative_to(cwd).as_posix() if absolute.is_relative_to(cwd) else absolute.as_posix()


def campaign_problems(folder: str | Path) -> list[str]:
    """Every problem of the campaign folder ``folder``, each ``<folder>/<file>[ line <n>]: <what>``
    (as the workflow words them), or ``[]``. Only reads the folder."""
    from calib.campaign import CampaignError, check_campaign, not_a_campaign

    shown = clean(_shown_folder(str(folder)), newlines=False)
    problem = not_a_campaign(folder, shown)
    if problem is not None:
        return [problem]
    try:
        check_campaign(folder)
    except CampaignError as exc:
        # calib names files relative to the campaign folder (and ends a long list with
        # "… and N more problems", which is not a file's problem)
        return [line if line.startswith("…") else f"{shown}/{line}" for line in clean(str(exc)).splitlines()]
    except (ValueError, OSError) as exc:  # ModelError, a file that cannot be read, …
        return [f"{shown}: {line}" for line in clean(str(exc)).splitlines()]
    return []


def cmd_check(args: argparse.Namespace) -> int:
    problems = campaign_problems(args.campaign)
    for line in problems:
        print(line)
    if problems:
        return 1
    print(f"{clean(_shown_folder(args.campaign), newlines=False)}: no problems found")
    return 0


# --------------------------------------------------------------------------------------
# simulate
# --------------------------------------------------------------------------------------


def cmd_simulate(argv: list[str]) -> int:
    from calib.simulate import __main__ as simulate

    argv = list(argv)
    # The simulator's default nominal model is raw/nominal.yaml of the source tree; an
    # installed package has its copy next to the workflow.
    if (
        argv
        and argv[0] in ("campaign", "truth")
        and not any(a == "--nominal" or a.startswith("--nominal=") for a in argv)
        and not simulate.NOMINAL.is_file()
        and workflow_files.nominal_model().is_file()
    ):
        argv += ["--nominal", str(workflow_files.nominal_model())]
    try:
        return simulate.main(argv)
    except (ValueError, OSError) as exc:  # a model file that does not load, a folder not writable, …
        print(f"{PROG} simulate: {clean(str(exc))}", file=sys.stderr)
        return 1


# --------------------------------------------------------------------------------------
# provenance
# --------------------------------------------------------------------------------------


def cmd_provenance(args: argparse.Namespace) -> int:
    from calib.artifact import read_provenance

    path = args.file
    shown = clean(path, newlines=False)
    if not Path(path).is_file():
        print(f"{PROG}: {shown}: {'not a file' if Path(path).exists() else 'no such file'}", file=sys.stderr)
        return 1
    try:
        record = read_provenance(path)
    except (ValueError, OSError) as exc:  # ArtifactError, not a Parquet file (ArrowInvalid), …
        reason = clean(str(exc), newlines=False)
        print(f"{PROG}: {shown}: not a calib artifact ({reason})", file=sys.stderr)
        return 1
    # ensure_ascii: every control or unusual character of a recorded name as a JSON escape
    print(json.dumps(record, indent=2, ensure_ascii=True))
    return 0


# --------------------------------------------------------------------------------------
# compensate
# --------------------------------------------------------------------------------------


def cmd_compensate(args: argparse.Namespace) -> int:
    import datetime as dt

    from calib.iso.compensate import CompensateError, compensate, read_targets, summary, write_program
    from calib.store.calibration import read_calibration

    try:
        targets = read_targets(args.targets)
        program = compensate(read_calibration(args.results), targets)
        created = dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
        write_program(program, args.output, Path(args.targets).name, created)
    except CompensateError as exc:
        print(f"{PROG} compensate: {clean(str(exc))}", file=sys.stderr)
        return 1
    for line in summary(program):
        print(line)
    print(f"program    {clean(str(args.output), newlines=False)}")
    return 0


# --------------------------------------------------------------------------------------
# plan
# --------------------------------------------------------------------------------------


def _half_box(text: str) -> tuple[float, float, float]:
    from calib.plan.programs import half_box_arg  # numpy: only for the command that takes it

    return half_box_arg(text)


def cmd_plan(args: argparse.Namespace) -> int:
    from calib.campaign import CampaignError
    from calib.model import ModelError
    from calib.plan.make import PlanError, augment_plan, make_plan
    from calib.plan.sheets import PLAN_FILE, SHEET_FILE, write_augment, write_plan

    campaign, out = Path(args.campaign).resolve(), Path(args.output).resolve()
    if out == campaign or campaign in out.parents:
        print(f"{PROG} plan: -o {clean(str(args.output))}: inside the campaign folder, which is never written to",
              file=sys.stderr)  # fmt: skip
        return 1
    try:
        if args.augment:
            augment = augment_plan(
                Path(args.campaign), poses=args.poses or 10, seed=args.seed, tool_half_box=args.tool_half_box
            )
            write_augment(augment, out)
            print(f"{augment.key}  {len(augment.program)} extra tool poses: worst U of the parameters over the ISO box "
                  f"{augment.u_before:.4f} -> {augment.u_after:.4f} mm")  # fmt: skip
        else:
            plan = make_plan(
                Path(args.campaign),
                poses=args.poses or 80,
                target_u=args.target_u,
                seed=args.seed,
                world_shots=args.world_shots,
                tool_half_box=args.tool_half_box,
            )
            record = write_plan(plan, out)
            box = plan.prediction.u_map[plan.prediction.u_map["region"] == "ISO box"]
            for key, table in plan.programs.items():
                print(f"{key:<16} {len(table):>4} poses")
            print(f"{record['total_shots']} shots, about {record['duration_hours']:.1f} h of shooting")
            print(f"predicted U over the ISO box: up to {box['U'].max():.4f} mm (95 %)")
            for note in plan.notes:
                print(f"note: {note}")
            if plan.advice is not None:
                print(f"advice: {plan.advice[0]} shots of each world nest: U up to {plan.advice[1]:.4f} mm")
    except (CampaignError, ModelError, PlanError) as exc:
        print(f"{PROG} plan: {clean(str(exc))}", file=sys.stderr)
        return 1
    print(f"plan       {clean(str(out / SHEET_FILE), newlines=False)} (and {PLAN_FILE})")
    return 0


# --------------------------------------------------------------------------------------
# the command line
# --------------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=_EPILOG,
        description="Kinematic calibration of the MedRUE robot from laser-tracker campaigns "
        f"(the Snakemake workflow in {workflow_files.workflow_dir()}).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run = sub.add_parser(
        "run",
        help="calibrate campaign folders (runs the Snakemake workflow)",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        usage=f"{PROG} run [-h] [--cores N] [CAMPAIGN ...] [-- SNAKEMAKE_ARGS ...]",
        description="Run the calibration workflow (snakemake) with this folder as its working directory: "
        "results/<campaign>/, reports/<campaign>/ and logs/ land here. Only what is out of "
        "date runs again.",
        epilog="Everything after -- goes to snakemake unchanged, e.g.\n"
        f"  {PROG} run raw/fixture -- -n            dry run: what would run, and why\n"
        f"  {PROG} run raw/fixture -- all_results   results/ only, no report\n"
        "Exit status: snakemake's (with several campaigns, that of the first that fails).",
    )
    run.add_argument(
        "campaigns",
        nargs="*",
        metavar="CAMPAIGN",
        help="campaign folder (one with a campaign.yaml, anywhere on disk); several are run one "
        "after the other; none: every campaign under raw/ of the working directory",
    )
    run.add_argument("--cores", "-c", default="all", metavar="N", help="CPU cores snakemake may use (default: all)")

    check = sub.add_parser(
        "check",
        help="list every problem of a campaign folder, without running anything",
        description="Read a campaign folder as the workflow does (campaign.yaml, the file layout, every "
        "session's data) and print every problem at once, one per line as "
        "<folder>/<file>[ line <n>]: <what is wrong>. Writes nothing. "
        "Exit status 0: no problems, 1: problems.",
    )
    check.add_argument("campaign", metavar="CAMPAIGN", help="the campaign folder")

    # parsed by the simulator itself (see main): listed here for the help only
    sub.add_parser(
        "simulate",
        add_help=False,
        help=f"simulate campaigns and robots (python -m calib.simulate; '{PROG} simulate --help' for its commands)",
    )

    comp = sub.add_parser(
        "compensate",
        help="a list of targets as a program of the calibrated robot, with each target's U",
        description="Turn TARGETS.csv (pose, x, y, z[, gamma]: where the SMR centre should go, in the world "
        "frame, mm, in the order the robot visits them from home) into PROGRAM.csv (pose, cmd_x, cmd_y, cmd_z, "
        "q1 … q6, U): the commands of the calibrated robot of RESULTS (a results/<campaign> folder), the "
        "guide's backlash compensated for this order, and U (mm), the radius holding the physical SMR centre "
        "with 95 % probability. A target the robot cannot reach stops it, naming its line and pose, and "
        "nothing is written. Exit status 0: written, 1: a problem.",
    )
    comp.add_argument("results", metavar="RESULTS", help="a calibrated campaign's results folder, e.g. results/fixture")
    comp.add_argument("targets", metavar="TARGETS.csv", help="the targets")
    comp.add_argument("-o", "--output", required=True, metavar="PROGRAM.csv", help="the program to write")

    plan = sub.add_parser(
        "plan",
        help="every session's program for a campaign not yet measured, and what it will achieve",
        description="From CAMPAIGN (a folder with campaign.yaml and its nominal model) write PLAN/<session key>"
        ".program.csv for every robot session of the reference design, PLAN/README.md (the sheet to measure by: "
        "what to shoot at each pose, the reference shots, the duration) and PLAN/plan.json (the predicted σ of every "
        "parameter and the predicted U over the ISO box). The tool poses are chosen for their information. With "
        "--augment, CAMPAIGN is a measured campaign and PLAN gets the extra tool poses (tool/ee<k>) that most reduce "
        "its worst predicted U. Exit status 0: written, 1: a problem.",
    )
    plan.add_argument("campaign", metavar="CAMPAIGN", help="the campaign folder")
    plan.add_argument("-o", "--output", required=True, metavar="PLAN", help="the folder to write the plan to")
    plan.add_argument("--poses", type=int, metavar="N", help="tool poses (default 80; with --augment, 10 extra)")
    plan.add_argument(
        "--target-u", type=float, metavar="MM", help="the fewest tool poses whose predicted worst U over the ISO "
        "box is at most MM (instead of --poses)",
    )  # fmt: skip
    plan.add_argument(
        "--world-shots", type=int, default=5, metavar="N", help="shots of each world nest in world/nests (default 5, "
        "the reference design's; more define the world frame better, which is most of U)",
    )  # fmt: skip
    plan.add_argument(
        "--tool-half-box", type=_half_box, metavar="X,Y,Z", help="half-sizes (mm, Φ_W) of the box about the ISO "
        "centre the tool poses are drawn from (default: 1.47, 1.5, 1.75 times the ISO box's, the reference design's "
        "±220 × ±90 × ±70 mm). The carriage's map is known only over the tool poses' q1: to use the robot beyond the "
        "ISO box, cover that volume, up to the guide's travel",
    )  # fmt: skip
    plan.add_argument("--augment", action="store_true", help="extra tool poses for a measured campaign")
    plan.add_argument("--seed", type=int, default=0, help="seed of the candidates and the prediction (default 0)")

    prov = sub.add_parser(
        "provenance",
        help="print the provenance record of an artifact",
        description="Print the medrue.provenance record of a Parquet artifact of the workflow (stage, "
        "inputs with their SHA-256, parameters, units, code version) as indented JSON. "
        "Exit status 1 for a file that is not an artifact.",
    )
    prov.add_argument("file", metavar="FILE", help="an artifact, e.g. results/fixture/world.parquet")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``medrue`` with ``argv`` (default: the process's arguments); returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "simulate":
        return cmd_simulate(argv[1:])
    extra: list[str] = []
    if argv and argv[0] == "run" and "--" in argv:
        cut = argv.index("--")
        argv, extra = argv[:cut], argv[cut + 1 :]
    args = build_parser().parse_args(argv)
    if args.command == "run":
        return cmd_run(args, extra)
    if args.command == "check":
        return cmd_check(args)
    if args.command == "provenance":
        return cmd_provenance(args)
    if args.command == "compensate":
        return cmd_compensate(args)
    if args.command == "plan":
        return cmd_plan(args)
    raise AssertionError(args.command)  # pragma: no cover (argparse allows no other)


if __name__ == "__main__":
    if hasattr(signal, "SIGPIPE"):
        signal.signal(signal.SIGPIPE, signal.SIG_DFL)
    raise SystemExit(main())
