"""A campaign's results tree written from an in-memory identification, as the workflow lays it
out, and the helpers that read a rendered report back (for the report's tests)."""

from __future__ import annotations

import base64
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from calib.campaign import iso_settings
from calib.identify.fit_quality import fit_quality, to_table
from calib.identify.lack_of_fit import lack_of_fit, tool_rows
from calib.iso.acceptance import acceptance_limits, acceptance_rule, verdict
from calib.iso.assess import assess
from calib.iso.shots import directions, iso_shots
from calib.model import save_model
from calib.store.paths import REPORT_KEYS
from calib.uncertainty.map import uncertainty_map
from tests.support.campaigns import budget_of

#: the report's input kinds (calib.store.paths.REPORT_KEYS) these results fill: all but the
#: hold-out validation, which write_results does not make
KINDS = tuple(k for k in REPORT_KEYS if k != "validation")
EVIL = "<script>alert(1)</script>"
EVIL_NEST = "<script>alert(2)</script>"
#: a session file name that is markup; its "/" makes "<script>alert(3)<" a folder of the key
EVIL_STEM = "<script>alert(3)</script>"


def write_results(sim, root: Path, models=("nominal", "calibrated"), rename_nest: dict | None = None) -> dict:
    """The pipeline's results tree for an identified campaign, as the workflow lays it out."""
    c, ident = sim.campaign, sim.ident
    inputs: dict[str, list[Path]] = {k: [] for k in KINDS}
    rename = rename_nest or {}

    def put(df: pd.DataFrame, rel: str, kind: str) -> None:
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        if rename and "nest" in df.columns:
            df = df.assign(nest=df["nest"].replace(rename))
        df.to_parquet(path)
        inputs[kind].append(path)

    for key, df in c.sessions.items():
        put(df, f"ingest/{key}.parquet", "ingest")
    put(ident.world.to_table(), "world.parquet", "world")
    for key, axes in ident.axes.items():
        put(axes.to_table(), f"axes/{key}.parquet", "axes")
        put(axes.residuals, f"axes/{key}.residuals.parquet", "residuals")
    for m, jp in ident.joints.items():
        put(jp.to_table(), f"joints/{m}.parquet", "joints")
        put(jp.estimates, f"joints/{m}.estimates.parquet", "estimates")
    quality = fit_quality(
        {k: a.to_table() for k, a in ident.axes.items()}, [jp.estimates for jp in ident.joints.values()]
    )
    put(to_table(quality), "fit_quality.parquet", "fit_quality")  # as the quality stage writes it
    put(ident.parameters, "model/parameters.parquet", "parameters")
    for key, st in ident.stations.items():
        put(st.to_table(), f"ingest/{key}.station.parquet", "stations")
    put(ident.world.outliers.reset_index(drop=True), "world.outliers.parquet", "outliers")
    for key, axes in ident.axes.items():
        put(axes.outliers.reset_index(drop=True), f"axes/{key}.outliers.parquet", "outliers")
    fit = ident.end_effector
    if fit is not None:  # the end-effector stage's tables, as calib.stages.endeffector writes them
        for kind, table in (
            ("parameters", fit.parameter_rows(c.nominal)),
            ("residuals", fit.residuals),
            ("identifiability", fit.identifiability_table()),
            ("combinations", fit.combinations()),
            (
                "lack_of_fit",
                lack_of_fit(
                    fit.maps, fit.map_cov, ident.maps, dict(c.nominal.home), tool_rows(fit.residuals, fit.map_shift)
                ),
            ),
        ):
            put(table.reset_index(drop=True), f"endeffector/{kind}.parquet", "endeffector")
        budget, noise = budget_of(sim)  # the uncertainty stage's two tables
        extra = [("sigma_r", "mm", noise.sigma_r, "sweeps"), ("sigma_t", "mm", noise.sigma_t, "sweeps")]
        extra.append(("parameters", "", float(len(budget.names)), "the end-effector fit"))
        put(budget.to_table({"unmodelled": "the tool shots"}, extra), "uncertainty/budget.parquet", "uncertainty")
        iso = iso_settings(c.config)
        if iso is not None:
            put(
                uncertainty_map(ident.calibrated, budget, iso, counts=(5, 3, 3)),
                "uncertainty/map.parquet",
                "uncertainty",
            )
    tables = {}
    for model in models:
        sessions = {k: v for k, v in c.sessions.items() if k.startswith(f"iso/{model}/")}
        tables[model] = assess(ident.world, sessions, model)
        put(tables[model], f"iso/{model}.parquet", "iso")
        shots = iso_shots(ident.world, sessions, model)  # as the ISO stage writes them beside the metrics
        put(shots, f"iso/{model}.shots.parquet", "iso_shots")
        put(directions(shots, model), f"iso/{model}.directions.parquet", "iso_directions")
    acceptance = c.config.get("acceptance")
    v = verdict(tables.get("calibrated"), acceptance_limits(acceptance), acceptance_rule(acceptance))
    put(v.to_table(), "verdict.parquet", "verdict")
    save_model(ident.calibrated, root / "model" / "calibrated.yaml")
    inputs["model"].append(root / "model" / "calibrated.yaml")
    return inputs


def evil_campaign(src: Path, dst: Path) -> Path:
    """A copy of the fixture's campaign.yaml (and model) with hostile free-text fields."""
    dst.mkdir(parents=True, exist_ok=True)
    cfg = yaml.safe_load((src / "campaign.yaml").read_text())
    cfg["name"] = EVIL
    cfg["tracker"]["serial"] = EVIL
    cfg["tracker"]["make"] = 'FARO "&" <b>'
    (dst / "campaign.yaml").write_text(yaml.safe_dump(cfg, allow_unicode=True))
    shutil.copy(src / cfg["model"], dst / cfg["model"])
    return dst


def _without_scripts(text: str) -> str:
    return re.sub(r"<script\b[^>]*>.*?</script>", "<script></script>", text, flags=re.DOTALL | re.IGNORECASE)


def _rows(text: str, cls: str) -> list[str]:
    return re.findall(rf'<tr class="{cls}[^"]*"[^>]*>.*?</tr>', text, flags=re.DOTALL)


def _plot(text: str, div_id: str) -> tuple[list, dict]:
    """The data and layout that the page passes to Plotly.newPlot for one figure."""
    start = re.search(rf'Plotly.newPlot\(\s*"{div_id}",\s*', text).end()
    dec = json.JSONDecoder()
    data, end = dec.raw_decode(text, start)
    layout, _ = dec.raw_decode(text, re.compile(r",\s*").match(text, end).end())
    return data, layout


def _values(v) -> np.ndarray:
    """A plotly data array: a list, or the typed-array form ``{"dtype", "bdata"}``."""
    if isinstance(v, dict):
        return np.frombuffer(base64.b64decode(v["bdata"]), dtype=np.dtype(v["dtype"]))
    return np.asarray(v, dtype=float)


def _cells(row: str) -> list[str]:
    return [re.sub(r"<[^>]+>", "", c) for c in re.findall(r"<t[dh][^>]*>(.*?)</t[dh]>", row, flags=re.DOTALL)]
