"""The ``cavebank`` command: one subcommand per stage of CavePerception."""

from __future__ import annotations

import argparse
import datetime as dt
import logging
import os
import signal
import sys
from pathlib import Path

from cavebank import __version__
from cavebank.errors import RefusedInput
from cavebank.scene.objects import CATALOG

# A command without PREFECT_API_URL starts Prefect's temporary API and waits 20 s for it by
# default: on 2 busy cores that is missed (`combination fit` and `identify` failed so three
# times in a row beside a two-year pipeline and a test run), so wait 2 minutes unless set.
# Set before any module imports Prefect, which reads its settings then.
os.environ.setdefault("PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS", "120")


class CommandError(RefusedInput, RuntimeError):
    """A command that cannot run as asked (a missing input, a bad combination of
    arguments): one line on stderr, exit code 2."""


def _catalog_build(args: argparse.Namespace) -> int:
    from cavebank.scene.acd import build_aircraft_catalog, write_catalog

    rows = build_aircraft_catalog(Path(args.config))
    write_catalog(rows, Path(args.out))
    print(f"wrote {len(rows)} aircraft types to {args.out}")
    return 0


def _catalog_check(args: argparse.Namespace) -> int:
    from cavebank.forward.hypotheses import load_space
    from cavebank.scene.field import LAYOUTS, load_layout
    from cavebank.scene.objects import load_objects

    objects = load_objects()
    print(f"objects: {len(objects)} types")
    for f in sorted(LAYOUTS.glob("*.csv")):
        print(f"layout {f.stem}: {load_layout(f).n_sensors} sensors")
    for f in sorted((CATALOG / "spaces").glob("*.yaml")):
        print(f"space {f.stem}: {load_space(f, objects).size:,} hypotheses")
    return 0


def _bank_build(args: argparse.Namespace) -> int:
    space = _validate_space(args.space)
    from flows.bank import build_bank

    if args.calibration:
        _require(args.calibration, "calibration store", "calibration.json")
    summary = build_bank(space=space, out=args.out, scheduler=args.scheduler,
                         overwrite=args.overwrite, calibration=args.calibration)
    print(f"bank: {summary['hypotheses']:,} hypotheses in {summary['store']} "
          f"({summary['built']:,} built now, {summary['wall_s']} s)")
    return 0


def _bank_info(args: argparse.Namespace) -> int:
    from cavebank.forward.bank import open_bank

    _require(args.url, "bank", "zarr.json")
    ds = open_bank(args.url, allow_partial=True)
    done = int(ds["chunk_done"].values.sum())
    print(ds)
    print(f"\nchunks built: {done} of {ds.sizes['bank_chunk']}; "
          f"fingerprint {ds.attrs['fingerprint'][:16]}")
    return 0


def _bank_plot(args: argparse.Namespace) -> int:
    import numpy as np

    from cavebank.forward.bank import open_bank
    from cavebank.report.plots import plot_activations

    _require(args.url, "bank", "zarr.json")
    ds = open_bank(args.url)
    indices = list(args.hypothesis)
    for t in args.type:
        match = np.flatnonzero((ds.type.values == t) & (ds.speed.values == args.speed)
                               & (ds.angle.values == 0) & (ds.direction.values == 1))
        if match.size == 0:
            raise CommandError(f"no hypothesis of type {t} at {args.speed} m/s, angle 0")
        indices.append(int(match[len(match) // 2]))
    print(f"wrote {plot_activations(ds, indices, args.out)}")
    return 0


def _world_generate(args: argparse.Namespace) -> int:
    from flows.history import generate_history

    s = generate_history(world=args.world, archive=args.archive, scheduler=args.scheduler,
                         overwrite=args.overwrite)
    print(f"archive {s['archive']}: world {s['world']}, {s['days']} days "
          f"({s['generated']} generated now, {s['wall_s']} s)")
    return 0


def _archive_import(args: argparse.Namespace) -> int:
    from cavebank.readings.ingest import import_readings

    summary = import_readings(args.file, args.archive, layout=args.layout)
    print(summary.text())
    return 0


def _archive_info(args: argparse.Namespace) -> int:
    from cavebank.readings import archive

    ds = archive.days(args.archive)
    log = archive.read_movements(args.archive)
    print(f"archive {args.archive}: {len(ds)} days"
          + (f", {ds[0]} to {ds[-1]}" if ds else "") + f"; {len(log):,} movements logged")
    if args.day:
        import datetime as dt

        print(archive.open_day(args.archive, dt.date.fromisoformat(args.day)))
    return 0


def _archive_plot(args: argparse.Namespace) -> int:
    from cavebank.readings import archive
    from cavebank.report.plots import plot_crossing

    log = archive.read_movements(args.archive)
    rows = log[log.movement_id == args.movement] if args.movement else \
        log[(log.object == args.object)] if args.object else log
    if rows.empty:
        raise CommandError("no such movement in the log")
    print(f"wrote {plot_crossing(args.archive, rows.iloc[0].to_dict(), args.out)}")
    return 0


def _inverse_run(args: argparse.Namespace) -> int:
    from cavebank.inverse.evaluation import text
    from flows.inverse import run_inverse

    figures = run_inverse(archive=args.archive, events=args.events, scheduler=args.scheduler,
                          overwrite=args.overwrite, settings=args.settings)
    print(text(figures))
    print(f"events: {args.events} (evaluation in {args.events.rstrip('/')}/evaluation.json)")
    return 0


def _inverse_evaluate(args: argparse.Namespace) -> int:
    from cavebank.inverse import evaluation

    figures = evaluation.evaluate_store(args.events, args.archive)
    print(evaluation.text(figures) if figures is not None else
          f"{args.archive} holds no movement log: nothing to evaluate against")
    return 0


def _train(args: argparse.Namespace) -> int:
    from cavebank.settings import resolve, train_settings
    from flows.train import train_models

    args.settings = str(resolve(args.settings))
    _require(args.settings, "training settings")
    train_settings(args.settings)          # validated before any flow starts
    train_models(events=args.events, archive=args.archive, out=args.out, device=args.device,
                 settings=args.settings)
    print((Path(args.out) / "table1.md").read_text())
    print(f"models and Table 1 in {args.out}")
    return 0


def _calibrate(args: argparse.Namespace) -> int:
    from cavebank.calibrate.store import shapes_line
    from cavebank.settings import calibration_settings, resolve

    _require(args.events, "events store", "zarr.json")
    _require(args.archive, "archive")
    _require(args.models, "models folder", "labels.parquet")
    args.space, args.settings, args.geometry = (str(resolve(f)) for f in (
        args.space, args.settings, args.geometry))
    for f in (args.space, args.settings, args.geometry):
        _require(f, "file")
    _validate_space(args.space)
    calibration_settings(args.settings)
    from flows.calibrate import calibrate_forward_model

    try:
        meta = calibrate_forward_model(events=args.events, archive=args.archive,
                                       models=args.models, space=args.space, out=args.out,
                                       settings=args.settings, geometry=args.geometry,
                                       overwrite=args.overwrite)
    except ValueError as e:
        raise CommandError(str(e)) from None
    f = meta["fit"]
    rms = f["rms_log_residual"]
    print(f"calibration {args.out}: {f['n_passes']} passes, {f['n_cells']:,} cells; "
          f"rms log-residual {rms['prior']:.3f} (prior) -> {rms['laws']:.3f} (laws) -> "
          f"{rms['laws_and_types']:.3f} (with the type factors)")
    for k, v in meta["laws"].items():
        print(f"  {k}: {v}")
    print(shapes_line(f))
    return 0


def _require(path: str | None, what: str, marker: str = "") -> None:
    """Stop with a clear error when an input store or file (a path or fsspec URL) is
    missing."""
    if path is None:
        return
    import fsspec

    fs, root = fsspec.core.url_to_fs(path)
    if not fs.exists(f"{root}/{marker}" if marker else root):
        raise CommandError(f"{what} {path} does not exist"
                         + (f" (no {marker})" if marker else ""))


def _validate_pipeline(path: str) -> None:
    """Read every settings file a pipeline names, before any Prefect API or Dask cluster
    starts (a bad key stops the run here, naming the file and the key), and resolve its
    space's and world's types against the object catalog."""
    from cavebank.settings import pipeline_files
    from cavebank.world.generation import load_world

    c = pipeline_files(path)
    _validate_space(c.space)
    load_world(c.world)


def _validate_space(path: str) -> str:
    """A hypothesis-space file validated and its types resolved, before anything
    starts; returns its path as found (``catalog/...`` from any directory)."""
    from cavebank.forward.hypotheses import load_space
    from cavebank.scene.objects import load_objects
    from cavebank.settings import resolve

    path = str(resolve(path))
    _require(path, "hypothesis space")
    load_space(path, load_objects())
    return path


def _match_run(args: argparse.Namespace) -> int:
    from flows.match import run_matching

    _require(args.events, "events store", "zarr.json")
    _require(args.bank, "bank", "zarr.json")
    _require(args.archive, "archive")
    _require(args.settings, "matching settings")
    if args.settings:
        from cavebank.settings import match_settings

        match_settings(args.settings)
    summary = run_matching(events=args.events, bank=args.bank, out=args.out,
                           archive=args.archive, scheduler=args.scheduler,
                           overwrite=args.overwrite, settings=args.settings)
    for k, v in summary.items():
        print(f"{k:>16}: {v:.4g}" if isinstance(v, float) else f"{k:>16}: {v}")
    print(f"matches: {args.out} (ranked/*.parquet, scores/*/*.parquet)")
    return 0


def _match_show(args: argparse.Namespace) -> int:
    from cavebank.match.matching import read_matches

    m = read_matches(args.out)
    if args.event:
        m = m[m["event_id"] == args.event]
        if m.empty:
            raise CommandError(f"no event {args.event} in {args.out}")
    cols = ["event_id", "scenario", "n_hred", "d_min", "n_htilde", "n_groups",
            "predicted_type", "true_type", "rank_type", "class_rank_type", "rank_cat17",
            "rank_arc"]
    print(m[cols].head(args.rows).to_string(index=False))
    return 0


def _levels(text: str) -> tuple[float, ...]:
    """``--levels 100,300,1000``: increasing thresholds, nT."""
    from cavebank.levels import check_levels

    try:
        return check_levels(tuple(float(v) for v in text.split(",")))
    except ValueError as e:
        raise argparse.ArgumentTypeError(f"{text!r}: {e} in nT, like 100,300") from None


def _scores(text: str) -> tuple[str, ...]:
    """``--scores sdist,signal``: fidelity's distances."""
    from cavebank.overlap import SCORES

    names = tuple(v.strip() for v in text.split(","))
    unknown = [v for v in names if v not in ("sdist", *SCORES)]
    if unknown:
        raise argparse.ArgumentTypeError(f"unknown score {unknown[0]!r}; expected any of "
                                         f"sdist, {', '.join(SCORES)}")
    return names


def _fidelity(args: argparse.Namespace) -> int:
    import pandas as pd

    from cavebank.report.fidelity import (
        hub_radii,
        paired_against,
        ranks_of,
        summary,
        true_motion_distances,
    )
    from cavebank.settings import match_settings, resolve

    if args.true_kinematics and not args.world:
        raise CommandError("--true-kinematics needs --world")
    base = _fidelity_base(args.against) if args.against else None
    _require(args.events, "events store", "zarr.json")
    _require(args.archive, "archive")
    # catalog/... defaults found from any working directory (an installed package too)
    args.space, args.geometry, args.settings = (str(resolve(f)) for f in (
        args.space, args.geometry, args.settings))
    for f in (args.space, args.geometry, args.settings, *([args.world] if args.world else []),
              *([args.radii] if args.radii else [])):
        _require(f, "file")
    _validate_space(args.space)
    if args.world:
        from cavebank.world.generation import load_world

        load_world(args.world)
    radii = pd.read_csv(args.radii) if args.radii else None
    lines = match_settings(args.settings).lines
    try:
        distances = true_motion_distances(
            args.events, args.archive, args.space, args.n, args.seed, args.geometry,
            args.before, args.after, args.min_overlap, lines, args.world,
            args.true_kinematics, tuple(args.levels), tuple(args.scores), args.scale_nt,
            args.on_grid)
        ranks = ranks_of(distances, radii)
    except ValueError as e:
        raise CommandError(str(e)) from None
    if args.out:
        ranks.to_csv(args.out, index=False)
    if args.radii_out:
        hub_radii(distances, args.hub_k).to_csv(args.radii_out, index=False)
    print(summary(ranks).to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    print(f"{len(distances.events)} events" + (f", per event: {args.out}" if args.out else ""))
    if base is not None:        # after --out is written: a mismatch loses no run
        try:
            paired = paired_against(ranks, base)
        except ValueError as e:
            raise CommandError(f"{args.against}: {e}") from None
        print(f"against {args.against} (group ranks 1-3, paired by day, 95 %):")
        signed = {c: "{:+.3f}".format for c in ("difference", "lo", "hi")}
        print(paired.to_string(index=False, formatters=signed,
                               float_format=lambda v: f"{v:.3f}"))
    return 0


def _fidelity_base(path: str):
    """``--against CSV``: another fidelity run's ``--out``, its columns checked."""
    import pandas as pd

    _require(path, "file")
    base = pd.read_csv(path)
    need = ["event_id", "day", "score", "hubness", "rank_type", "rank_cat17", "rank_arc"]
    missing = [c for c in need if c not in base.columns]
    if missing:
        raise CommandError(f"{path}: no column {missing[0]!r}; expected the CSV that "
                           "cavebank fidelity --out writes")
    return base


def _classify(args: argparse.Namespace) -> int:
    from flows.train import classify_events

    _require(args.events, "events store", "zarr.json")
    _require(args.models, "models folder")
    n = classify_events(events=args.events, models=args.models)
    print(f"classified {n:,} events of {args.events}")
    return 0


def _pairs(items: list[str], option: str, what: str, marker: str) -> dict[str, str]:
    """NAME=STORE arguments, each store checked."""
    out = {}
    for item in items:
        name, sep, store = item.partition("=")
        if not sep:
            raise CommandError(f"{option} wants NAME=STORE, got {item!r}")
        if "://" not in store:
            _require(store, f"{what} of {name}", marker)
        out[name] = store
    return out


def _report(args: argparse.Namespace) -> int:
    from flows.report import write_report

    _require(args.models, "models folder", "labels.parquet")
    ident = _pairs(args.identification, "--identification", "identification store",
                   "identification.json")
    base = _report_base(args.against) if args.against else None
    figures = write_report(models=args.models, identification=ident, out=args.out)
    print(Path(figures["report"]).read_text())
    print(f"report: {figures['report']}")
    if base is not None:        # after the report is written: a mismatch loses no run
        import pandas as pd

        from cavebank.report.comparison import (
            EVENTS_FILE,
            paired_markdown,
            paired_runs,
            plot_paired,
        )

        try:
            paired = paired_runs(pd.read_parquet(Path(args.out) / EVENTS_FILE), base)
        except ValueError as e:
            raise CommandError(f"{args.against}: {e}") from None
        paired.to_csv(Path(args.out) / "against.csv", index=False, float_format="%.4f")
        md = paired_markdown(paired, args.against)
        (Path(args.out) / "against.md").write_text(md + "\n![differences](against.png)\n")
        plot_paired(paired, Path(args.out) / "against.png")
        print(md)
        print(f"against: {Path(args.out) / 'against.md'}")
    return 0


def _report_base(folder: str):
    """``--against REPORT``: another report's per-event answers, their columns checked."""
    import pandas as pd

    from cavebank.report.comparison import COLUMNS, EVENTS_FILE

    path = Path(folder) / EVENTS_FILE
    _require(str(path), "per-event answers of a report")
    base = pd.read_parquet(path)
    missing = [c for c in COLUMNS if c not in base.columns]
    if missing:
        raise CommandError(f"{path}: no column {missing[0]!r}; expected the file that "
                           "cavebank report writes")
    return base


def _combination_fit(args: argparse.Namespace) -> int:
    from flows.train import fit_combination

    _require(args.events, "events store", "zarr.json")
    _require(args.models, "models folder", "phi.json")
    _require(args.matches, "results store", "matches.json")
    path = fit_combination(events=args.events, models=args.models, matches=args.matches,
                           bank=args.bank)
    print(f"combination fitted: {path}")
    return 0


def _identify(args: argparse.Namespace) -> int:
    from cavebank.identify.identification import read_identification, text
    from flows.identify import identify_events

    _require(args.events, "events store", "zarr.json")
    _require(args.models, "models folder", "phi.json")
    _require(args.matches, "results store", "matches.json")
    summary = identify_events(events=args.events, models=args.models, matches=args.matches,
                              out=args.out, bank=args.bank)
    print(text(read_identification(args.out), args.show))
    print(f"identified {summary['events']:,} events into {args.out}")
    return 0


def _pipeline_run(args: argparse.Namespace) -> int:
    from cavebank.settings import resolve
    from flows.pipeline import pipeline

    args.config = str(resolve(args.config))
    _require(args.config, "pipeline configuration")
    _validate_pipeline(args.config)
    figures = pipeline(config=args.config, scheduler=args.scheduler, overwrite=args.overwrite)
    print(Path(figures["report"]).read_text())
    print("A few identifications (CavePerception):")
    print(figures["identification_sample"])
    print(f"pipeline done in {figures['wall_s']:.0f} s; the report: {figures['report']}")
    return 0


def _coldstart_run(args: argparse.Namespace) -> int:
    from cavebank.settings import coldstart_settings, pipeline_settings, resolve
    from flows.coldstart import cold_start

    args.config = str(resolve(args.config))
    _require(args.config, "cold-start configuration")
    s = coldstart_settings(args.config)
    _require(pipeline_settings(s.pipeline).models, "the pipeline's models folder")
    _require(s.matches, "results store")
    out = cold_start(config=args.config)
    print(Path(out["md"]).read_text())
    print(f"cold start done in {out['wall_s']:.0f} s: {out['csv']}, {out['png']}")
    return 0


def _sweep_run(args: argparse.Namespace) -> int:
    from cavebank.report.sweep import points, write_point
    from cavebank.settings import resolve, sweep_settings
    from flows.sweep import sweep

    args.config = str(resolve(args.config))
    _require(args.config, "sweep configuration")
    s = sweep_settings(args.config)
    for p in points(s):     # every point's settings validated before any flow starts
        _validate_pipeline(str(write_point(s, p, args.config)))
    out = sweep(config=args.config, scheduler=args.scheduler, overwrite=args.overwrite)
    print(f"sweep of {len(out['points'])} points done in {out['wall_s']:.0f} s: {out['csv']}")
    for png in out["pngs"]:
        print(f"  {png}")
    return 0


def _scheduler_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scheduler", default=os.environ.get("CAVEBANK_DASK_SCHEDULER"),
                   help="Dask scheduler address (default: $CAVEBANK_DASK_SCHEDULER, "
                        "else a LocalCluster)")


def _scene_and_forward(stages: argparse._SubParsersAction) -> None:
    """Subcommands of the catalog and the bank."""
    cat = stages.add_parser("catalog", help="object catalog: build from the FAA ACD, check")
    cat_cmd = cat.add_subparsers(dest="command", required=True)
    b = cat_cmd.add_parser("build", help="rebuild catalog/aircraft.csv from the FAA table")
    b.add_argument("--config", default=str(CATALOG / "acd.yaml"),
                   help="what to take from the FAA table (default: catalog/acd.yaml)")
    b.add_argument("--out", default=str(CATALOG / "aircraft.csv"),
                   help="catalog CSV written (default: catalog/aircraft.csv)")
    b.set_defaults(fn=_catalog_build)
    c = cat_cmd.add_parser("check", help="validate objects, layouts and spaces")
    c.set_defaults(fn=_catalog_check)

    bank = stages.add_parser("bank", help="hypothesis bank: build, inspect")
    bank_cmd = bank.add_subparsers(dest="command", required=True)
    b = bank_cmd.add_parser("build", help="simulate a hypothesis space into a Zarr bank")
    b.add_argument("--space", required=True, help="hypothesis space YAML")
    b.add_argument("--out", required=True, help="store path or fsspec URL")
    b.add_argument("--calibration", help="calibration store (cavebank calibrate): simulate "
                   "with its fitted forward model (default: the catalog's prior)")
    _scheduler_option(b)
    b.add_argument("--overwrite", action="store_true",
                   help="replace a store made from another catalog, space or version "
                        "(a store of the same fingerprint is always resumed)")
    b.set_defaults(fn=_bank_build)
    i = bank_cmd.add_parser("info", help="summarise a bank")
    i.add_argument("url", help="bank store (path or fsspec URL)")
    i.set_defaults(fn=_bank_info)
    g = bank_cmd.add_parser("plot", help="PNG of the field and some activation matrices")
    g.add_argument("url", help="bank store (path or fsspec URL)")
    g.add_argument("--hypothesis", type=int, nargs="*", default=[], help="indices to show")
    g.add_argument("--type", nargs="*", default=[], help="types to show (angle 0, +x)")
    g.add_argument("--speed", type=float, default=5.0, help="speed of --type panels, m/s")
    g.add_argument("--out", default="bank.png", help="PNG written (default: bank.png)")
    g.set_defaults(fn=_bank_plot)


def _world(stages: argparse._SubParsersAction) -> None:
    """Subcommands of the world and the archive."""
    world = stages.add_parser("world", help="historical world: generate readings and log")
    world_cmd = world.add_subparsers(dest="command", required=True)
    w = world_cmd.add_parser("generate", help="generate a world's days into an archive")
    w.add_argument("--world", required=True, help="world YAML (catalog/worlds/*.yaml)")
    w.add_argument("--archive", required=True, help="archive folder or fsspec URL")
    _scheduler_option(w)
    w.add_argument("--overwrite", action="store_true",
                   help="replace an archive made by another world configuration or version")
    w.set_defaults(fn=_world_generate)

    arch = stages.add_parser("archive", help="archive of readings: import, inspect")
    arch_cmd = arch.add_subparsers(dest="command", required=True)
    i = arch_cmd.add_parser("import", help="import real readings (CSV or Parquet, long format)")
    i.add_argument("file", help="readings file: CSV or Parquet, time,sensor_id,x_nT,y_nT,z_nT")
    i.add_argument("--archive", required=True, help="archive folder or fsspec URL")
    i.add_argument("--layout", default="paper", help="sensor layout of the readings")
    i.set_defaults(fn=_archive_import)
    i = arch_cmd.add_parser("info", help="days and movements of an archive")
    i.add_argument("archive", help="archive folder or fsspec URL")
    i.add_argument("--day", help="show the xarray view of one day (YYYY-MM-DD)")
    i.set_defaults(fn=_archive_info)
    i = arch_cmd.add_parser("plot", help="PNG of the reports during one logged movement")
    i.add_argument("archive", help="archive folder or fsspec URL")
    i.add_argument("--movement", help="movement id (default: the first)")
    i.add_argument("--object", help="the first movement of this type instead")
    i.add_argument("--out", default="crossing.png", help="PNG written (default: crossing.png)")
    i.set_defaults(fn=_archive_plot)


def _inverse_and_classify(stages: argparse._SubParsersAction) -> None:
    """Subcommands of inverse modeling and the classifiers."""
    inv = stages.add_parser("inverse", help="inverse modeling: events of the archive")
    inv_cmd = inv.add_subparsers(dest="command", required=True)
    i = inv_cmd.add_parser("run", help="detect the events of every archive day, evaluate")
    i.add_argument("--archive", required=True, help="archive of readings")
    i.add_argument("--events", required=True, help="events store (Zarr)")
    i.add_argument("--settings", help="inverse settings file (default catalog/inverse.yaml; "
                   "catalog/inverse-live.yaml: the baseline of the day before)")
    _scheduler_option(i)
    i.add_argument("--overwrite", action="store_true",
                   help="replace an events store made with other settings or an older version")
    i.set_defaults(fn=_inverse_run)
    i = inv_cmd.add_parser("evaluate", help="evaluate events against the movement log")
    i.add_argument("--archive", required=True, help="archive with its movement log")
    i.add_argument("--events", required=True, help="events store (Zarr)")
    i.set_defaults(fn=_inverse_evaluate)

    tr = stages.add_parser("train", help="classifiers of events: Random, RF, XGBoost, "
                                         "Transformer; Table 1")
    tr.add_argument("--events", required=True, help="events store (Zarr)")
    tr.add_argument("--archive", required=True, help="for the movement log (labels)")
    tr.add_argument("--out", required=True, help="folder for models and Table 1")
    tr.add_argument("--device", default="cpu", help="torch device of the Transformer")
    tr.add_argument("--settings", default="catalog/train.yaml",
                    help="training settings YAML (default: %(default)s; "
                         "catalog/train-held-out.yaml holds 20 types out of every fit)")
    tr.set_defaults(fn=_train)

    ca = stages.add_parser("calibrate", help="fit the forward model on the archive's "
                           "labelled training events (a calibration store for the bank)")
    ca.add_argument("--events", required=True, help="events store (Zarr)")
    ca.add_argument("--archive", required=True, help="archive: readings and movement log")
    ca.add_argument("--models", required=True, help="folder of cavebank train (its split)")
    ca.add_argument("--space", default="catalog/spaces/default.yaml",
                    help="hypothesis space: sensor model and types (default: %(default)s)")
    ca.add_argument("--out", required=True, help="calibration store (folder)")
    ca.add_argument("--settings", default="catalog/calibrate.yaml",
                    help="calibration settings (default: %(default)s)")
    ca.add_argument("--geometry", default="catalog/geometry.yaml",
                    help="the prior geometry and magnetics (default: %(default)s)")
    ca.add_argument("--overwrite", action="store_true",
                    help="replace a calibration made from other inputs")
    ca.set_defaults(fn=_calibrate)

    cl = stages.add_parser("classify", help="classify events with saved models (new days)")
    cl.add_argument("--events", required=True, help="events store (Zarr)")
    cl.add_argument("--models", required=True, help="folder written by cavebank train")
    cl.set_defaults(fn=_classify)


def _identify_and_report(stages: argparse._SubParsersAction) -> None:
    """Subcommands of the combination, the identification, the report."""
    fu = stages.add_parser("combination",
                           help="CavePerception's combination of phi(E) and the matching")
    fu_cmd = fu.add_subparsers(dest="command", required=True)
    i = fu_cmd.add_parser("fit", help="fit it on the saved split (evidence on training, "
                          "weights on validation), saved beside the classifiers")
    i.add_argument("--events", required=True, help="events store (Zarr)")
    i.add_argument("--models", required=True, help="folder written by cavebank train")
    i.add_argument("--matches", required=True, help="results store of cavebank match run")
    i.add_argument("--bank", help="its bank, where it is now (default: where the results "
                   "store recorded it; checked to be the same bank)")
    i.set_defaults(fn=_combination_fit)

    idn = stages.add_parser("identify", help="CavePerception's answer for every event into "
                            "an identification store (the fitted combination applied)")
    idn.add_argument("--events", required=True, help="events store (Zarr)")
    idn.add_argument("--models", required=True, help="folder written by cavebank train "
                     "(with the combination of cavebank combination fit)")
    idn.add_argument("--matches", required=True, help="results store of cavebank match run")
    idn.add_argument("--bank", help="the results store's bank, where it is now (default: "
                     "where the results store recorded it; checked to be the same bank)")
    idn.add_argument("--out", required=True, help="identification store (folder or fsspec URL)")
    idn.add_argument("--show", type=int, default=5, help="identifications printed (default 5)")
    idn.set_defaults(fn=_identify)

    rp = stages.add_parser("report", help="Table 1 with CavePerception, group-rank PNGs "
                           "(reads the stores, fits nothing)")
    rp.add_argument("--models", required=True, help="folder written by cavebank train")
    rp.add_argument("--identification", nargs="+", required=True, metavar="NAME=STORE",
                    help="Table 1 row name and identification store, e.g. "
                         "CavePerception=data/identification")
    rp.add_argument("--out", required=True, help="report folder")
    rp.add_argument("--against", metavar="REPORT",
                    help="another run's report folder of the same test split: each figure "
                         "paired with its, event by event, with 95 %% intervals by day "
                         "(against.md, .csv and .png in --out)")
    rp.set_defaults(fn=_report)


def _pipeline(stages: argparse._SubParsersAction) -> None:
    """Subcommands of the whole pipeline."""
    pl = stages.add_parser("pipeline", help="every stage, end to end (Algorithm 1)")
    pl_cmd = pl.add_subparsers(dest="command", required=True)
    _run_options(pl_cmd.add_parser("run", help="bank, history, inverse, train, match, "
                                   "combination, identify, report"),
                 "pipeline", "catalog/pipelines/demo.yaml", _pipeline_run)


def _sweep(stages: argparse._SubParsersAction) -> None:
    """The robustness sweep."""
    _run_options(stages.add_parser("sweep", help="the whole pipeline over a grid of world "
                                   "difficulty knobs: a CSV and PNG curves"),
                 "sweep", "catalog/sweeps/default.yaml", _sweep_run)


def _coldstart(stages: argparse._SubParsersAction) -> None:
    """The learning curve over days of labelled history."""
    c = stages.add_parser("coldstart", help="the type answer by days of labelled history "
                          "(0: the bank alone), on one pipeline's stores: a table and a PNG")
    c.add_argument("--config", default="catalog/coldstart.yaml",
                   help="cold-start YAML (default: %(default)s)")
    c.set_defaults(fn=_coldstart_run)


def _run_options(p: argparse.ArgumentParser, what: str, config: str, fn) -> None:
    """--config, --scheduler and --overwrite of a command that runs a flow."""
    p.add_argument("--config", default=config, help=f"{what} YAML (default: %(default)s)")
    _scheduler_option(p)
    p.add_argument("--overwrite", action="store_true",
                   help="replace stores made with other settings or an older version")
    p.set_defaults(fn=fn)


def _fidelity_command(stages: argparse._SubParsersAction) -> None:
    """Subcommands of forward-model fidelity."""
    fi = stages.add_parser("fidelity", help="the forward model against labelled events at "
                           "their true motion (group ranks of the true classes)")
    fi.add_argument("--events", required=True, help="events store (Zarr)")
    fi.add_argument("--archive", required=True, help="archive (its movement log)")
    fi.add_argument("--space", default="catalog/spaces/default.yaml",
                    help="hypothesis space: sensor model and types (default: %(default)s)")
    fi.add_argument("--geometry", default="catalog/geometry.yaml",
                    help="forward-model geometry and magnetics (default: %(default)s)")
    fi.add_argument("-n", type=int, default=60, help="events sampled (default: 60)")
    fi.add_argument("--seed", type=int, default=0, help="seed of the sample")
    fi.add_argument("--before", type=dt.date.fromisoformat, metavar="YYYY-MM-DD",
                    help="only events of earlier days (the training split's)")
    fi.add_argument("--after", type=dt.date.fromisoformat, metavar="YYYY-MM-DD",
                    help="only events of this day and later (the test split's)")
    fi.add_argument("--scores", type=_scores, default=("sdist",), metavar="NAME,...",
                    help="sdist, tanimoto, dice, signal (default: sdist)")
    fi.add_argument("--scale-nt", type=float, default=40.0, metavar="NT",
                    help="the signal score's log-deviation scale, nT (default: 40)")
    fi.add_argument("--radii-out", metavar="CSV",
                    help="write each type's CSLS radius over these events, per score")
    fi.add_argument("--hub-k", type=int, default=10,
                    help="nearest events a radius averages (default: 10)")
    fi.add_argument("--radii", metavar="CSV",
                    help="radii of other events (--radii-out): rank with CSLS too")
    fi.add_argument("--on-grid", action="store_true",
                    help="simulate at the bank grid's point nearest the true motion")
    fi.add_argument("--min-overlap", type=int, metavar="ROWS",
                    help="partial matching (default: the paper's full-length diagonals)")
    fi.add_argument("--settings", default="catalog/match.yaml",
                    help="matching settings whose bus lines the distance counts "
                         "(default: catalog/match.yaml)")
    fi.add_argument("--world", help="simulate with this world's own physics at its mean "
                    "moments instead of the forward model (the ceiling of a calibration)")
    fi.add_argument("--true-kinematics", action="store_true",
                    help="with --world: each movement's own speed change or stop")
    fi.add_argument("--levels", type=_levels, default=(), metavar="NT,NT,...",
                    help="thermometer-code both sides by these increasing deviation "
                         "thresholds, nT (cavebank.levels; default: binary, as the bank)")
    fi.add_argument("--out", help="CSV of the per-event ranks")
    fi.add_argument("--against", metavar="CSV",
                    help="another run's --out on the same events (another geometry, say): "
                         "print each share's difference with its 95 %% interval by day")
    fi.set_defaults(fn=_fidelity)


def _match(stages: argparse._SubParsersAction) -> None:
    """Subcommands of matching."""
    ma = stages.add_parser("match", help="matching: every event against its H_red of the bank")
    ma_cmd = ma.add_subparsers(dest="command", required=True)
    i = ma_cmd.add_parser("run", help="score, rank and summarise (settings: catalog/match.yaml)")
    i.add_argument("--events", required=True, help="events store (Zarr)")
    i.add_argument("--bank", required=True, help="hypothesis bank (Zarr)")
    i.add_argument("--out", required=True, help="results store (folder)")
    i.add_argument("--archive", help="archive whose movement log gives the true classes")
    i.add_argument("--settings", help="matching settings (default: catalog/match.yaml)")
    _scheduler_option(i)
    i.add_argument("--overwrite", action="store_true",
                   help="replace results made with other settings, inputs or version")
    i.set_defaults(fn=_match_run)
    i = ma_cmd.add_parser("show", help="print ranked events")
    i.add_argument("--out", required=True, help="results store (folder)")
    i.add_argument("--event", help="one event id")
    i.add_argument("--rows", type=int, default=20, help="rows printed (default: 20)")
    i.set_defaults(fn=_match_show)


def _live(args: argparse.Namespace) -> int:
    from cavebank.live.service import Live

    live = Live(args.config, args.inbox)
    print(f"live: {live.identifier.n_hypotheses:,} hypotheses in memory; watching "
          f"{args.inbox}; identifications into {live.out}/live", flush=True)
    try:
        n = live.run(args.poll_s, args.stop_when_idle)
    except KeyboardInterrupt:
        n = live.written
    print(f"live: {n:,} identifications written", flush=True)
    return 0


def _live_command(stages: argparse._SubParsersAction) -> None:
    """The live path."""
    lv = stages.add_parser("live", help="identify events as their readings arrive in an "
                           "inbox (the bank held in memory), appending to the pipeline's "
                           "identification store")
    lv.add_argument("--config", required=True, help="pipeline file (its inverse settings "
                    "take the previous_day baseline, e.g. catalog/pipelines/live.yaml)")
    lv.add_argument("--inbox", required=True, help="folder the sensor gateway writes "
                    "readings files into (the import format)")
    lv.add_argument("--poll-s", type=float, default=0.2, help="seconds between polls of an "
                    "idle inbox (default 0.2)")
    lv.add_argument("--stop-when-idle", type=float, metavar="S", help="stop once the inbox "
                    "has brought nothing for S seconds (default: run until Ctrl-C)")
    lv.set_defaults(fn=_live)


class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line on stderr, exit code 2."""

    def error(self, message: str):
        self.exit(2, f"error: {self.prog}: {message}\n")


def parser() -> argparse.ArgumentParser:
    """The argument parser of the ``cavebank`` command."""
    p = _Parser(prog="cavebank", description=__doc__)
    p.add_argument("-v", "--verbose", action="store_true",
                   help="log at INFO level, and show the traceback of an error")
    p.add_argument("--version", action="version", version=f"cavebank {__version__}")
    stages = p.add_subparsers(dest="stage", required=True, metavar="STAGE")
    _scene_and_forward(stages)
    _world(stages)
    _inverse_and_classify(stages)
    _identify_and_report(stages)
    _pipeline(stages)
    _sweep(stages)
    _coldstart(stages)
    _fidelity_command(stages)
    _match(stages)
    _live_command(stages)
    return p


def _terminated(signum: int, frame: object) -> None:
    """SIGTERM as an exit, not a kill: Prefect marks the flow run crashed and then
    re-delivers the signal to the handler it found; under the default one the process
    died at once and Prefect's temporary API server (a uvicorn subprocess, stopped at
    exit) lived on as an orphan. Raised as SystemExit, the exit handlers run."""
    raise SystemExit(128 + signum)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``cavebank`` console script."""
    args = parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    previous = signal.signal(signal.SIGTERM, _terminated)
    try:
        return args.fn(args)
    except RefusedInput as err:
        if args.verbose:
            raise
        print(f"error: {err}", file=sys.stderr)
        return 2
    finally:
        signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
