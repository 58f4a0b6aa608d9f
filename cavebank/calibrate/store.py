"""The calibration store: a fitted forward model, versioned and fingerprinted.

A folder, written whole under a temporary name and renamed (a killed run leaves the
previous store, or none, and a rerun fits again to the same bytes)::

    calibration/
      calibration.json   format, fingerprint, inputs, site, settings, laws, fit figures
      geometry.yaml      the prior geometry with the fitted magnetics: the forward model
                         that ``cavebank bank build --calibration`` simulates with
      types.csv          per type: passes, and for its wheels and its engines the mean
                         log-factor, weight and factor
      shapes.csv         per type: its shape's search (cavebank.calibrate.shape): the best
                         height, tyre factor and engine shift, the costs at the rules and
                         there, the leave-one-out gain and whether it was accepted (empty
                         unless the shapes are fitted to the passes)
      ranking.csv        with shapes chosen by the ranking (cavebank.calibrate.choice): per
                         type tried, its choice and the sample's hits before and after
      ranking-sample.csv the events it chose on, with the true type's rank at the rules,
                         under the choice, and under the choice made without their days
      rejected.csv       training events that are not passes, with their reason

The fingerprint is the stage's version, its settings, and its inputs: the events store,
the saved split, the movement log, the prior geometry and the catalog, the hypothesis
space. The ``site`` (the archive, its layout and its movement log's digest,
:func:`cavebank.readings.archive.movements_digest`) says whose recordings fitted it: a
bank built from it belongs there, wherever the archive has been copied.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
import yaml

from cavebank import versioning
from cavebank.calibrate import VERSION
from cavebank.calibrate.calibration import Fit, calibrate_passes
from cavebank.calibrate.choice import RankingChoice, choose_shapes, ranking_sample
from cavebank.calibrate.passes import training_passes
from cavebank.classify.dataset import LABELS_FILE
from cavebank.errors import RefusedInput
from cavebank.forward.bank import sensor_model
from cavebank.forward.hypotheses import load_space
from cavebank.inverse import eventstore
from cavebank.readings import archive
from cavebank.scene.field import load_layout
from cavebank.scene.objects import load_objects
from cavebank.settings import CATALOG, CalibrationSettings, calibration_settings

FORMAT = "cavebank-calibration/1"
META, GEOMETRY, TYPES, REJECTED = "calibration.json", "geometry.yaml", "types.csv", "rejected.csv"
SHAPES = "shapes.csv"
RANKING, RANKING_SAMPLE = "ranking.csv", "ranking-sample.csv"


class CalibrationMismatch(RefusedInput, RuntimeError):
    """A calibration store made from other inputs, settings or version."""


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


@dataclass(frozen=True)
class Calibration:
    """A calibration store, read.

    Attributes
    ----------
    path : the folder
    meta : ``calibration.json``
    geometry_yaml : the calibrated geometry (the forward model to simulate with)
    factors : ``types.csv``
    """

    path: Path
    meta: dict
    geometry_yaml: Path
    factors: pd.DataFrame

    @property
    def fingerprint(self) -> str:
        return str(self.meta["fingerprint"])

    @property
    def site(self) -> dict:
        return dict(self.meta["site"])


def read_calibration(path: str | Path) -> Calibration:
    """A calibration store.

    Raises
    ------
    FileNotFoundError
        If ``path`` holds no complete calibration.
    CalibrationMismatch
        If it was written in another format.
    """
    p = Path(path)
    if not (p / META).exists():
        raise FileNotFoundError(f"{p}: no calibration (no {META}); make one with "
                                "cavebank calibrate")
    meta = json.loads((p / META).read_text())
    if meta.get("format") != FORMAT:
        raise CalibrationMismatch(f"{p}: format {meta.get('format')!r}, not {FORMAT}; "
                                  "rerun cavebank calibrate --overwrite")
    return Calibration(p, meta, p / GEOMETRY, pd.read_csv(p / TYPES))


# the ranking's steps added after stores were made; at 0 a step tries nothing
_LATER_STEPS = ("engine_fine_step_m", "moment_log_step")


def fingerprinted(settings: CalibrationSettings) -> dict:
    """The settings a calibration's fingerprint holds: without the ranking's steps added
    later (the finer engine step, the moments' step) where they are 0, so that the stores
    made before those settings existed keep theirs."""
    raw = settings.model_dump()
    for key in _LATER_STEPS:
        if not raw["type_geometry"][key]:
            del raw["type_geometry"][key]
    return raw


def plan_fingerprint(events_url: str, archive_url: str, models_dir: str, space_path: str,
                     settings: dict, geometry_yaml: Path) -> tuple[str, dict]:
    """The fingerprint of a calibration and the inputs it is made of."""
    catalog = sorted([CATALOG / "aircraft.csv", CATALOG / "vehicles.csv", Path(geometry_yaml)],
                     key=lambda f: f.name)
    objects = load_objects(geometry_yaml=Path(geometry_yaml))
    inputs = {"events": eventstore.fingerprint_of(events_url),
              "labels": _sha((Path(models_dir) / LABELS_FILE).read_bytes()),
              "movements": archive.movements_digest(archive_url),
              "catalog": _sha(b"".join(f.name.encode() + f.read_bytes() for f in catalog)),
              "space": _sha(load_space(space_path, objects).canonical().encode())}
    return versioning.fingerprint("calibrate", VERSION, settings, inputs), inputs


def calibrate(events_url: str, archive_url: str, models_dir: str, space_path: str,
              out: str, settings_path: str | Path = CATALOG / "calibrate.yaml",
              geometry_yaml: str | Path = CATALOG / "geometry.yaml",
              overwrite: bool = False) -> Calibration:
    """Fit the forward model on the training split of an archive and write the store.

    A store of the same fingerprint is kept as it is (nothing to do); one of another is
    refused, or replaced with ``overwrite``.

    Raises
    ------
    CalibrationMismatch
        If ``out`` holds a calibration of other inputs and not ``overwrite``.
    ValueError
        If the training split has no passes.
    """
    settings = calibration_settings(settings_path)
    geometry_yaml = Path(geometry_yaml)
    fp, inputs = plan_fingerprint(events_url, archive_url, models_dir, space_path,
                                  fingerprinted(settings), geometry_yaml)
    target = Path(out)
    if (target / META).exists():
        old = read_calibration(target)
        if old.fingerprint == fp:
            return old
        if not overwrite:
            raise CalibrationMismatch(
                f"{target} holds a calibration with fingerprint {old.fingerprint[:12]}, not "
                f"{fp[:12]} (other events, split, log, catalog, space, settings or version); "
                "rerun with --overwrite to replace it")
    objects = load_objects(geometry_yaml=geometry_yaml)
    space = load_space(space_path, objects)
    layout, model = load_layout(space.layout), sensor_model(space, geometry_yaml)
    passes, rejected = training_passes(
        events_url, archive_url, models_dir, set(space.types), space.start_position, space.dt,
        settings.margin_s, settings.max_per_type, settings.max_events, settings.seed)
    if not passes:
        raise ValueError(f"{events_url}: the training split has no labelled aircraft events "
                         f"of the space's types to calibrate on ({len(rejected)} rejected)")
    prior = yaml.safe_load(geometry_yaml.read_text())
    field = settings.earth_field
    fit = calibrate_passes(passes, geometry_yaml, layout, model, prior["magnetics"],
                           (field.inclination_deg, field.declination_deg), settings.scale_nT,
                           settings.row_step, settings.max_cells,
                           (settings.gear_height_m.min, settings.gear_height_m.max),
                           settings.seed, settings.type_factors, settings.type_geometry)
    search, choice = settings.type_geometry, None
    if search.method == "ranking":
        sample = ranking_sample(events_url, archive_url, models_dir, space, layout,
                                search.ranking.events, search.ranking.seed, search.ranking.lines)
        choice = choose_shapes(sample, calibrated_geometry(prior, fit), space, layout, search)
        fit = dataclasses.replace(fit, type_geometry=choice.type_geometry)
    meta = {"format": FORMAT, "fingerprint": fp, "fingerprint_scheme": versioning.SCHEME,
            "version": VERSION, "inputs": inputs, "settings": settings.model_dump(),
            "site": {"archive": str(Path(archive_url).resolve()) if "://" not in archive_url
                     else archive_url, "layout": layout.name,
                     "movements": inputs["movements"]},
            "prior": str(geometry_yaml), "laws": fit.laws.magnetics(),
            "fit": {"n_passes": len(passes), "n_rejected": len(rejected),
                    "n_cells": fit.n_cells, "rms_log_residual": fit.rms,
                    "gear_height_profile": fit.profile,
                    "gear_height_at_bound": fit.at_bound,
                    "earth_field_deg": list(fit.laws.earth_field),
                    "motion_source": pd.Series([p.motion_source for p in passes])
                    .value_counts().to_dict(),
                    "type_factor_variance": dict(fit.factors.attrs),
                    "type_geometry": _shapes_meta(search.method, fit, choice)}}
    _write(target, meta, fit, prior, rejected, choice)
    return read_calibration(target)


def calibrated_geometry(prior: dict, fit: Fit) -> dict:
    """The prior geometry with the fitted magnetics and the types' factors (with
    ``per_part`` factors, the engines' apart as ``type_engine_factor``)."""
    def per_type(column: str) -> dict[str, float]:
        return {str(t): round(float(f), 6) for t, f in zip(fit.factors["type"],
                                                           fit.factors[column], strict=True)}

    magnetics = {**prior["magnetics"], **fit.laws.magnetics(), "type_factor": per_type("factor")}
    if fit.parts == "per_part":
        magnetics["type_engine_factor"] = per_type("engine_factor")
    out = {**prior, "magnetics": magnetics}
    if fit.type_geometry:
        out["type_geometry"] = fit.type_geometry
    return out


def _shapes_meta(method: str, fit: Fit, choice: RankingChoice | None) -> dict:
    """What the types' shapes came to: the types searched (fitted or tried by the ranking)
    and those that keep a shape, and for the ranking its sample's shares of hits."""
    if choice is None:
        return {"method": method, "searched": int((fit.shapes["n_candidates"] > 0).sum()),
                "accepted": len(fit.type_geometry)}
    return {"method": method, "searched": len(choice.table), "accepted": len(fit.type_geometry),
            "chosen": int(choice.table["chosen"].sum()), "held_out_gain": choice.accepted,
            "sample_events": len(choice.sample), "share": choice.share}


def shapes_line(fit_meta: dict) -> str:
    """One line on the types' shapes of a store's ``fit`` figures."""
    g = fit_meta["type_geometry"]
    line = f"type geometry ({g['method']}): {g['accepted']} of {g['searched']} types keep a shape"
    if g["method"] != "ranking":
        return line
    s = g["share"]
    return (f"{line}; the sample's true type in the ranking's top: {s['rules']:.1%} at the "
            f"rules, {s['chosen']:.1%} chosen (in-sample), {s['held_out']:.1%} on held-out "
            f"days ({'kept' if g['held_out_gain'] else 'not kept: no held-out gain'}); per "
            f"type {s['rules_per_type']:.1%}, {s['chosen_per_type']:.1%}, "
            f"{s['held_out_per_type']:.1%}")


def _write(target: Path, meta: dict, fit: Fit, prior: dict, rejected: pd.DataFrame,
           choice: RankingChoice | None = None) -> None:
    tmp = target.with_name(f".{target.name}.tmp-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    header = (f"# The forward model calibrated by cavebank calibrate (fingerprint "
              f"{meta['fingerprint'][:12]}) on {meta['site']['archive']}:\n# the prior "
              f"{meta['prior']} with the fitted magnetics. Written, not edited.\n")
    (tmp / GEOMETRY).write_text(header + yaml.safe_dump(calibrated_geometry(prior, fit),
                                                        sort_keys=False))
    fit.factors.to_csv(tmp / TYPES, index=False)
    fit.shapes.to_csv(tmp / SHAPES, index=False)
    if choice is not None:
        choice.table.to_csv(tmp / RANKING, index=False)
        choice.sample.to_csv(tmp / RANKING_SAMPLE, index=False)
    rejected.to_csv(tmp / REJECTED, index=False)
    (tmp / META).write_text(json.dumps(meta, indent=1, sort_keys=True, default=float) + "\n")
    old = target.with_name(f".{target.name}.old-{os.getpid()}")
    if target.exists():
        os.replace(target, old)
    os.replace(tmp, target)
    shutil.rmtree(old, ignore_errors=True)
