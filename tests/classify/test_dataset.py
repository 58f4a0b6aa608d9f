"""The labelled split's held-out types: nothing fitted sees their events. Shuffling the
labels of the held-out types' movements among themselves leaves every fitted artifact
byte-equal: the classifiers, phi(E) and the calibration."""

import datetime as dt
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from cavebank.calibrate import store
from cavebank.classify import training
from cavebank.classify.dataset import (
    HELD_OUT,
    OUTSIDE,
    history,
    load_labelled,
    read_labels,
    temporal_split,
)
from cavebank.scene.objects import CATALOG
from cavebank.settings import TrainSettings
from tests.classify.test_training import CFG
from tests.conftest import demo_world_events, small_calibration

pytestmark = pytest.mark.slow


def _shuffle_movements(archive: Path, held: list[str]) -> None:
    """Rotate the object (type, cat17, ARC) of the held-out types' movements by one among
    themselves, in every day's movement files."""
    files = sorted(archive.glob("movements/*/*.parquet"))
    frames = [pd.read_parquet(f) for f in files]
    allm = pd.concat(frames, keys=range(len(frames)))
    rows = allm.index[allm["object"].isin(held).to_numpy()]
    cols = ["object", "cat17", "arc"]
    allm.loc[rows, cols] = np.roll(allm.loc[rows, cols].to_numpy(), 1, axis=0)
    for i, f in enumerate(files):
        allm.loc[i].reset_index(drop=True).astype(frames[i].dtypes.to_dict()).to_parquet(f)


def _fitted(models: Path, calibration: Path) -> dict[str, bytes]:
    """The fitted files of a models folder and a calibration store: everything but the
    split and the Table 1 rows (test-split scores, which the held-out types' test events
    enter, and timings)."""
    scores = ("labels.parquet", "rows.json", "row.json", "table1.md", "table1.csv")
    out = {str(p.relative_to(models)): p.read_bytes() for p in sorted(models.rglob("*"))
           if p.is_file() and p.name not in scores}
    # the fitted geometry (its values: the header names the store's fingerprint and
    # archive, which the shuffled log changes, as calibration.json does) and type factors
    out["calibration/geometry.yaml"] = yaml.safe_dump(
        yaml.safe_load((calibration / "geometry.yaml").read_text())).encode()
    out["calibration/types.csv"] = (calibration / "types.csv").read_bytes()
    return out


@pytest.fixture
def one_torch_thread():
    """Torch on one thread for the test, restored after: the two fits below must be
    byte-equal, and in one clean-clone run (at bac62b5) a fit on two threads chose other
    phi(E) mixture weights than its twin; it did not recur alone, so thread scheduling,
    not the held-out labels, is the suspect."""
    import torch
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def test_shuffling_held_out_labels_leaves_every_fitted_artifact_byte_equal(tmp_path,
                                                                           one_torch_thread):
    archive, events = demo_world_events(tmp_path, "held", 5, (25, 30))
    labels = load_labelled(events, archive, CFG.min_type_count, train_share=0.6,
                           val_share=0.2).labels
    train_types = labels.loc[labels["split"] == "train", "true_type"].value_counts()
    held = sorted(train_types.index[-2:])            # two of the rarest training types
    assert len(held) == 2
    cfg = TrainSettings.model_validate({**CFG.model_dump(), "held_out_types": {"names": held}})
    space = str(CATALOG / "spaces" / "demo.yaml")
    settings = small_calibration(tmp_path / "calibrate.yaml", max_per_type=3, max_events=20)
    fitted = []
    for run in ("a", "b"):
        arch = tmp_path / f"archive-{run}"
        shutil.copytree(archive, arch)
        ev = tmp_path / f"events-{run}.zarr"
        shutil.copytree(events, ev)
        if run == "b":
            _shuffle_movements(arch, held)
        models = tmp_path / f"models-{run}"
        training.train_all(str(ev), str(arch), models, cfg=cfg)
        cal = store.calibrate(str(ev), str(arch), str(models), space,
                              str(tmp_path / f"cal-{run}"), settings)
        fitted.append((read_labels(models), _fitted(models, Path(cal.path))))
    (la, fa), (lb, fb) = fitted
    # the shuffle reached the held-out events, and they are apart from every fit
    apart = la["split"] == HELD_OUT
    assert apart.any() and set(la.loc[apart, "true_type"]) == set(held)
    assert (la["true_type"] != lb["true_type"]).any()
    assert not (la.loc[la["split"].isin(["train", "validation"]), "true_type"]
                .isin(held)).any()
    assert sorted(fa) == sorted(fb) and len(fa) > 10
    for name in fa:
        assert fa[name] == fb[name], name


def _days(n: int, per_day: int = 3) -> np.ndarray:
    start = dt.date(2024, 1, 1)
    return np.array([start + dt.timedelta(days=i) for i in range(n) for _ in range(per_day)])


def test_a_history_keeps_the_last_days_before_the_test_days():
    """20 days: temporal_split tests the last 5 (days 15-19). 7 days of history are days
    8-14: 7 * 0.6 / 0.75 = 5.6, so 6 train (8-13) and 1 validates (14); days 0-7 are
    outside."""
    days = _days(20)
    split = temporal_split(days, 0.6, 0.15)
    got = history(split, days, 7, 0.6, 0.15)
    day = np.array([(d - dt.date(2024, 1, 1)).days for d in days])
    want = np.where(day >= 15, "test", np.where(day >= 14, "validation",
                    np.where(day >= 8, "train", OUTSIDE)))
    assert list(got) == list(want)
    assert list(history(split, days, None)) == list(split)
    assert set(history(split, days, 0)) == {"test", OUTSIDE}
    with pytest.raises(ValueError, match="one labelled day"):
        history(split, days, 1)


@settings(max_examples=40, deadline=None)
@given(n_days=st.integers(12, 60), n=st.integers(2, 400), gap=st.integers(0, 3))
def test_a_history_never_moves_the_test_days_and_stays_within_its_window(n_days, n, gap):
    """Any span (with a few days without events): the test events are the same, every
    training day precedes every validation day, and both lie in the window."""
    days = _days(n_days)
    days = days[(np.arange(days.size) // 3) % (gap + 1) == 0] if gap else days
    split = temporal_split(days, 0.6, 0.15)
    first = min(days[split == "test"])
    for h in (2, n % 90 + 2, n):
        window = sorted(set(d for d, s in zip(days, split, strict=True)
                            if s != "test" and (first - d).days <= h))
        if not window:
            assert set(history(split, days, h)) <= {"test", OUTSIDE}
            continue
        if len(window) == 1:
            with pytest.raises(ValueError):
                history(split, days, h)
            continue
        got = history(split, days, h)
        assert list(got == "test") == list(split == "test")
        train, val = days[got == "train"], days[got == "validation"]
        assert train.size and val.size and max(train) < min(val)
        assert min(train) >= first - dt.timedelta(days=h) and max(val) < first
        assert set(days[got == OUTSIDE]).isdisjoint(window)
