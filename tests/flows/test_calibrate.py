"""The calibration flow through Prefect writes what the stage writes in process, and the
bank flow built from it records it."""

import pytest

from cavebank.calibrate import store
from cavebank.forward import bank
from cavebank.scene.objects import CATALOG
from tests.conftest import demo_world_events, saved_split, small_calibration

pytestmark = pytest.mark.slow


def test_calibration_flow_and_its_bank(prefect_api, tmp_path):
    from flows.bank import build_bank
    from flows.calibrate import calibrate_forward_model

    archive_url, events_url = demo_world_events(tmp_path, "flowcal", 3, (25, 30))
    models = saved_split(events_url, archive_url, tmp_path / "models")
    settings = small_calibration(tmp_path / "calibrate.yaml", max_per_type=3, max_events=20)
    space = str(CATALOG / "spaces" / "demo.yaml")
    ref = store.calibrate(events_url, archive_url, str(models), space, str(tmp_path / "ref"),
                          settings)
    meta = calibrate_forward_model(events=events_url, archive=archive_url,
                                   models=str(models), space=space,
                                   out=str(tmp_path / "cal"), settings=str(settings))
    assert meta == ref.meta
    for name in ("calibration.json", "geometry.yaml", "types.csv", "rejected.csv"):
        assert (tmp_path / "cal" / name).read_bytes() == (ref.path / name).read_bytes()
    out = str(tmp_path / "bank.zarr")
    summary = build_bank(space=space, out=out, calibration=str(tmp_path / "cal"))
    assert summary["calibration"] == ref.fingerprint
    assert bank.stores.open_group(out, "r").attrs["calibration"]["site"] == ref.site
