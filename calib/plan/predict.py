"""What a plan will achieve, predicted by the pipeline itself.

The plan's programs are measured on a simulated robot that is exactly the nominal model, with
the campaign's tracker (its noise from campaign.yaml's ``tracker.mpe``) standing where the
reference design puts it, 2–4 m from the ISO box, and the nests where the reference design
puts them. The in-memory identification (:func:`calib.identify.identify`, the workflow's
stages) and the uncertainty budget (:func:`calib.uncertainty.estimate.estimate_budget`, the
``uncertainty`` stage's) then give the σ of every parameter and the U-map over the ISO box,
as a run on the measured campaign will report them: the RMS and the mean over
:data:`STATIONS` tracker stations, since where the tracker will stand is not known yet.

What it cannot know: what the real robot does outside its model, and its repeatability; the
simulated robot has the simulator's (servo jitter 1e-4°, 1 µm on q1). A real campaign states
both from its own shots.
"""

from __future__ import annotations

import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from calib.campaign import Campaign, key_folder, pose_rows, read_campaign
from calib.campaign.config import CampaignConfig
from calib.identify import Identification, identify
from calib.identify.direct_inputs import direct_inputs
from calib.limits import DEFAULT_TRACKER_MPE, tracker_mpe
from calib.model import Model, save_model
from calib.plan.programs import WORLD_NEST_SHOTS
from calib.simulate import TrackerNoise, make_scenario, simulate_campaign
from calib.simulate.nonideal import OutsideModel
from calib.simulate.writer import write_campaign
from calib.uncertainty.estimate import IsoRun, Sweep, estimate_budget, tracker_position
from calib.uncertainty.map import uncertainty_map

__all__ = ["Prediction", "campaign_budget", "direct_prior", "measure_plan", "plan_noise", "predict"]

Array = NDArray[np.float64]

#: tracker stations the prediction averages over: the σ of the world frame depends on where
#: the tracker stands, which a plan does not know
STATIONS = 3


def plan_noise(mpe: Mapping[str, float] | None) -> TrackerNoise:
    """The tracker noise of the prediction: the simulator's (half a FARO ION's MPE), its
    constant parts scaled by ``a`` and its distance parts by ``b`` of campaign.yaml's
    ``tracker.mpe`` against the project's default MPE (:data:`calib.limits.DEFAULT_TRACKER_MPE`).

    >>> plan_noise(None) == TrackerNoise()
    True
    >>> round(plan_noise({"a_um": 30.0, "b_um_per_m": 6.0}).trans_a, 4)
    0.01
    """
    base = TrackerNoise()
    if mpe is None:
        return base
    fa = float(mpe["a_um"]) / DEFAULT_TRACKER_MPE["a_um"]
    fb = float(mpe["b_um_per_m"]) / DEFAULT_TRACKER_MPE["b_um_per_m"]
    return TrackerNoise(base.range_a * fa, base.range_b * fb, base.trans_a * fa, base.trans_b * fb)


def measure_plan(
    nominal: Model,
    config: Mapping[str, Any],
    iso: Mapping[str, Any],
    programs: Mapping[str, pd.DataFrame],
    seed: int,
    folder: Path,
    truth: Model | None = None,
    tool: bool = True,
    world_shots: int = WORLD_NEST_SHOTS,
    outside: OutsideModel | None = None,
) -> Campaign:
    """The plan measured on a simulated ``truth`` (default: ``nominal``), written as a campaign
    folder in ``folder`` and read back; ``outside``: the true robot's errors outside its
    geometric model (:mod:`calib.simulate.nonideal`), or none.

    ``config``: campaign.yaml as :func:`calib.campaign.config.load_config` reads it; ``iso``
    its box in mm (:func:`calib.campaign.config.iso_settings`). ``tool``: with the tool and ISO
    sessions (False: the direct sessions alone).
    """
    mpe = (config.get("tracker") or {}).get("mpe")
    scenario = make_scenario(
        truth or nominal,
        seed,
        layout={m: {link: list(names) for link, names in links.items()} for m, links in config["nests"].items()},
        targets=dict(config["targets"]),
        iso=dict(iso),
        smr_diameter=2.0 * CampaignConfig.from_mapping(config).smr_radius_mm,
        noise=plan_noise(mpe),
        outside=outside,
    )
    sessions = simulate_campaign(
        scenario, nominal, iso_sessions=int(tool), tool_sessions=int(tool), programs=programs, world_shots=world_shots
    )
    folder.mkdir(parents=True, exist_ok=True)
    model_file = folder.parent / f"{folder.name}-nominal.yaml"
    save_model(nominal, model_file)
    write_campaign(folder, scenario, sessions, model_file)
    return read_campaign(folder)


def campaign_budget(
    ident: Identification, sessions: Mapping[str, pd.DataFrame], scale: float, with_noise: bool = False
) -> Any:
    """The uncertainty budget (:class:`~calib.uncertainty.budget.Budget`) of a campaign identified
    in memory, as the workflow's ``uncertainty`` stage makes it from the artifacts. ``scale``:
    the tracker's length-proportional u (mm per mm: half its MPE's b). ``with_noise``: return
    ``(budget, the tracker's noise along and across its line of sight)``."""
    trackers = {k: tracker_position(st.T_L0_Ls) for k, st in ident.stations.items()}
    sweeps = [
        Sweep(pose_rows(sessions[k]), a.to_table(), a.residuals, trackers.get(k, np.zeros(3)))
        for k, a in ident.axes.items()
        if key_folder(k) == "joints"
    ]
    runs = [
        IsoRun(pose_rows(df), trackers.get(k, np.zeros(3)))
        for k, df in sessions.items()
        if k.startswith("iso/nominal/")
    ]
    fit = ident.end_effector
    if fit is None:
        raise ValueError("a campaign without tool sessions has no uncertainty budget")
    kept = fit.residuals[~fit.residuals["outlier"]]
    dof = float(np.sum(kept[["rx", "ry", "rz"]].to_numpy() ** 2) / fit.sigma**2)
    names, cov = fit.estimated
    guide = fit.guide[:, :4] if len(fit.guide) else None
    budget, noise, _ = estimate_budget(
        names, cov, sweeps, runs, fit.residuals, dof, ident.world.T_W_L, trackers, scale, guide=guide
    )
    return (budget, noise) if with_noise else budget


@dataclass(frozen=True)
class Prediction:
    """What a plan is predicted to give.

    Attributes
    ----------
    parameters : one row per parameter the campaign will identify: ``parameter, group, unit,
        std`` (mm or deg), the σ the run will report.
    u_map : the uncertainty map over the ISO box and twice it (:data:`calib.uncertainty.map.MAP_COLUMNS`).
    ident : the identification of the first simulated measurement.
    """

    parameters: pd.DataFrame
    u_map: pd.DataFrame
    ident: Identification


def _replicate_seed(seed: int, r: int) -> int:
    return seed + 7919 * r


def predict(
    nominal: Model,
    config: Mapping[str, Any],
    iso: Mapping[str, Any],
    programs: Mapping[str, pd.DataFrame],
    seed: int,
    stations: int = STATIONS,
    world_shots: int = WORLD_NEST_SHOTS,
) -> Prediction:
    """Measure the plan on the simulated nominal robot and identify it (module docstring), once
    for each of ``stations`` tracker stations: the σ is their RMS, the U-map their mean."""
    tables, maps, idents = [], [], []
    mpe = (config.get("tracker") or {}).get("mpe")
    for r in range(stations):
        with tempfile.TemporaryDirectory(prefix="medrue-plan-") as tmp:
            campaign = measure_plan(
                nominal,
                config,
                iso,
                programs,
                _replicate_seed(seed, r),
                Path(tmp) / "predicted",
                world_shots=world_shots,
            )
            ident = identify(campaign.sessions, campaign.config, campaign.nominal, campaign.smr_radius)
        table = ident.parameters
        tables.append(table[np.isfinite(table["std"].to_numpy(dtype=float))].set_index("parameter"))
        budget = campaign_budget(ident, campaign.sessions, tracker_mpe(mpe)[1] / 2.0)
        maps.append(uncertainty_map(ident.calibrated, budget, iso))
        idents.append(ident)
    parameters = tables[0][["group", "unit"]].copy()
    parameters["std"] = np.sqrt(np.mean([t["std"].reindex(parameters.index) ** 2 for t in tables], axis=0))
    u_map = maps[0].copy()
    if all(len(m) == len(u_map) and np.allclose(m[["x", "y", "z"]], u_map[["x", "y", "z"]]) for m in maps):
        u_columns = [c for c in u_map.columns if c.startswith("U")]
        u_map[u_columns] = np.mean([m[u_columns].to_numpy(dtype=float) for m in maps], axis=0)
    return Prediction(parameters.reset_index(), u_map, idents[0])


def direct_prior(
    nominal: Model,
    config: Mapping[str, Any],
    iso: Mapping[str, Any],
    programs: Mapping[str, pd.DataFrame],
    seed: int,
    world_shots: int = WORLD_NEST_SHOTS,
) -> Array:
    """``(26, 26)`` groups 1–4's joint covariance over :data:`~calib.identify.tool_names.DIRECT_NAMES`
    from the direct sessions of the plan alone, as the end-effector fit takes it as its prior."""
    with tempfile.TemporaryDirectory(prefix="medrue-plan-") as tmp:
        campaign = measure_plan(
            nominal, config, iso, programs, seed, Path(tmp) / "direct", tool=False, world_shots=world_shots
        )
        ident = identify(campaign.sessions, campaign.config, campaign.nominal, campaign.smr_radius)
    return direct_inputs(ident.world, ident.joints, campaign.nominal).direct_cov()
