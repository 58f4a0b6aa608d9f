"""Training end to end on a small world: Table 1, saved models, predictions written back
to the events store, the Prefect flow."""

import json

import numpy as np
import pytest
import zarr

from cavebank.classify import models, training
from cavebank.classify.dataset import load_labelled, read_labels, validation_halves
from cavebank.classify.metrics import weighted_prf
from cavebank.inverse import eventstore
from cavebank.settings import TrainSettings
from tests.conftest import demo_world_events

pytestmark = pytest.mark.slow

CFG = TrainSettings.model_validate({
    "split": {"train_share": 0.6, "val_share": 0.2}, "min_type_count": 3,
    "confidence_threshold": 0.5, "seed": 0, "search_max_train": 200,
    "search": {"random": [{}], "rf": [{"n_estimators": 30}, {"n_estimators": 30, "max_depth": 6}],
               "xgboost": [{"n_estimators": 30, "max_depth": 3}],
               "transformer": [{"d_model": 16, "epochs": 2, "max_len": 32}]}})


@pytest.fixture(scope="module")
def small_events(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("train")
    return demo_world_events(tmp, "train", 5, (25, 30))


def test_temporal_split_keeps_days_apart(small_events):
    arch, events = small_events
    data = load_labelled(events, arch, min_type_count=3, train_share=0.6, val_share=0.2)
    train, val, test = data.split()
    days = data.labels["day"].to_numpy()
    assert days[train].max() < days[val].min() <= days[val].max() < days[test].min()
    # the classifiers' validation is the earlier half of the validation; the combination's
    # the later half, disjoint, and together all of it
    choices, weights = validation_halves(data.labels)
    assert np.array_equal(np.flatnonzero(choices), val)
    whole = (data.labels["split"] == "validation").to_numpy()
    assert not (choices & weights).any() and np.array_equal(choices | weights, whole)
    ids = data.labels["event_id"].to_numpy()
    assert weights.any() and ids[choices].max() < ids[weights].min()
    assert abs(int(choices.sum()) - int(weights.sum())) <= 1 or len(set(days[whole])) > 1
    assert set(data.labels["arc"]) <= set("ABCDEF")
    # the type classes are those with >= 3 events in the training split only
    raw = load_labelled(events, arch, min_type_count=1, train_share=0.6, val_share=0.2)
    counts = raw.labels["type"][train].value_counts()
    vocab = set(counts.index[counts >= 3])
    assert set(data.labels["type"]) - {"Unknown"} == vocab


def test_train_all_writes_table_models_and_predictions(small_events, tmp_path):
    arch, events = small_events
    rows = training.train_all(events, arch, tmp_path, cfg=CFG)
    assert {(r["model"], r["task"]) for r in rows} == {
        (m, t) for m in ("Random", "RF", "XGBoost", "Transformer", "phi(E)")
        for t in ("arc", "cat17", "type")}
    # the split is saved with the models and phi(E) is the validation's best mixture
    labels = read_labels(tmp_path)
    assert list(labels["split"].unique()) == ["train", "validation", "test"]
    phi = models.read_phi(tmp_path)
    data = load_labelled(events, arch, 3, train_share=0.6, val_share=0.2)
    val = data.split()[1]
    fp = data.fingerprint
    for task, chosen in phi["tasks"].items():
        assert abs(sum(chosen["weights"].values()) - 1) < 1e-9
        assert set(chosen["weights"]) <= {"rf", "xgboost", "transformer"}
        y = data.labels[task].to_numpy()[val]
        for name in ("rf", "xgboost", "transformer"):   # a single model is a mixture too
            single = models.load(tmp_path / task / name, fp)
            f1 = weighted_prf(y, single.predict(data.inputs.subset(val)))[2]
            assert chosen["validation_f1"] >= f1 - 1e-12, (task, name)
    table = (tmp_path / "table1.md").read_text()
    assert "| Transformer |" in table and "arc f1" in table
    for r in rows:
        assert 0 <= r["f1"] <= 1
    m = models.load(tmp_path / "type" / "transformer", fp)
    assert m.classes_.size >= 2
    g = zarr.open_group(events, mode="r")[f"days/{eventstore.days(events)[0].isoformat()}"]
    cls = np.array(g["class_arc"][:].tolist())
    conf = g["confidence_arc"][:]
    assert cls.size == g.attrs["n"] and np.all((conf >= 0) & (conf <= 1))
    assert set(cls) <= set("ABCDEF") | {"unclassified"}
    assert g.attrs["classified_by"] == "phi"
    json.loads((tmp_path / "rows.json").read_text())


def test_train_flow(prefect_api, small_events, tmp_path, monkeypatch):
    from flows.train import train_models

    arch, events = small_events
    monkeypatch.setattr(training, "train_settings", lambda path=None: CFG)
    rows = train_models(events=events, archive=arch, out=str(tmp_path))
    assert len(rows) == 15 and (tmp_path / "table1.csv").exists()


def test_interrupted_training_resumes_without_refitting(small_events, tmp_path, monkeypatch):
    """A training stopped after some models were saved fits only the rest when run again
    and ends with the Table 1 and the phi(E) of an uninterrupted training."""
    arch, events = small_events
    whole = training.train_all(events, arch, tmp_path / "whole", cfg=CFG)
    fit = training._make
    fitted = []

    def counting(name, params, seed, device):
        fitted.append(name)
        if name == "xgboost" and fitted.count("xgboost") == 2:   # the second task's XGBoost
            raise KeyboardInterrupt
        return fit(name, params, seed, device)

    monkeypatch.setattr(training, "_make", counting)
    with pytest.raises(KeyboardInterrupt):
        training.train_all(events, arch, tmp_path / "resumed", cfg=CFG)
    before = list(fitted)
    fitted.clear()
    monkeypatch.setattr(training, "_make", lambda *a: (fitted.append(a[0]), fit(*a))[1])
    resumed = training.train_all(events, arch, tmp_path / "resumed", cfg=CFG)
    # arc's four models and cat17's random and rf (two rf candidates + the fit) were done
    assert before[:7] == ["random", "rf", "rf", "rf", "xgboost", "transformer", "random"]
    assert fitted == ["xgboost", "transformer"] + ["random", "rf", "rf", "rf", "xgboost",
                                                   "transformer"]

    def table(rows):
        return [{k: v for k, v in r.items() if k != "seconds"} for r in rows]

    assert table(resumed) == table(whole)
    assert models.read_phi(tmp_path / "resumed") == models.read_phi(tmp_path / "whole")
    # other settings are not taken for done
    other = CFG.model_copy(update={"seed": 1})
    fitted.clear()
    training.train_all(events, arch, tmp_path / "resumed", tasks=("arc",), cfg=other)
    assert fitted.count("rf") == 3


def test_later_days_are_classified_with_the_threshold_the_models_were_trained_with(
        small_events, tmp_path):
    """A pipeline's own training settings reach its nightly classification: the threshold
    is saved with the models. Below it an answer is ``unclassified``; a folder saved
    before the threshold was kept takes catalog/train.yaml's."""
    import shutil

    from cavebank.settings import train_settings

    arch, events = small_events
    strict = CFG.model_copy(update={"confidence_threshold": 0.9})
    training.train_all(events, arch, tmp_path / "m", cfg=strict, into_events=False)
    assert models.confidence_threshold(tmp_path / "m") == 0.9
    later = str(tmp_path / "later.zarr")
    shutil.copytree(events, later)
    training.classify(later, tmp_path / "m")
    day = eventstore.days(later)[0].isoformat()
    g = zarr.open_group(later, mode="r")[f"days/{day}"]
    for task in ("arc", "cat17", "type"):
        cls = np.array(g[f"class_{task}"][:].tolist())
        conf = g[f"confidence_{task}"][:]
        assert np.array_equal(cls == "unclassified", conf < 0.9), task
    assert (np.array(g["class_cat17"][:].tolist()) == "unclassified").any()
    phi = models.read_phi(tmp_path / "m")
    del phi["confidence_threshold"]
    (tmp_path / "m" / models.PHI_FILE).write_text(json.dumps(phi))
    assert models.confidence_threshold(tmp_path / "m") == \
        train_settings().confidence_threshold
