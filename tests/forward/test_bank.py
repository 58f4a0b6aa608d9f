"""The Zarr bank: exact round trip, laziness, selection, fingerprints, partial stores."""

import dask
import dask.array as da
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from cavebank import bits, versioning
from cavebank.forward import VERSION, bank
from cavebank.forward.hypotheses import load_space
from cavebank.forward.simulate import Motion, simulate
from cavebank.scene.objects import load_objects


def build_in_process(url, plan):
    bank.create_store(url, plan)
    for c in range(plan.n_chunks):
        bank.build_chunk(c, url, plan)
    bank.consolidate(url)


@pytest.fixture(scope="module")
def small_plan(objects, tmp_path_factory):
    import yaml

    from tests.conftest import SMALL_SPACE

    path = tmp_path_factory.mktemp("space") / "small.yaml"
    path.write_text(yaml.safe_dump(SMALL_SPACE))
    return bank.plan_bank(load_space(path, objects), objects)


@pytest.fixture(scope="module")
def small_bank(small_plan, tmp_path_factory):
    url = str(tmp_path_factory.mktemp("bank") / "small.zarr")
    build_in_process(url, small_plan)
    return url


@settings(max_examples=60, deadline=None)
@given(arrays(np.bool_, st.tuples(st.integers(0, 40), st.integers(1, 200))))
def test_pack_round_trips_any_matrix(m):
    n_bytes = 8 * -(-m.shape[1] // 64)
    packed = bits.pack(m, n_bytes)
    assert packed.shape == (m.shape[0], n_bytes) and packed.dtype == np.uint8
    assert np.array_equal(bits.unpack(packed, m.shape[1]), m)


def test_pack_is_one_bit_per_cell():
    m = np.zeros((3, 121), bool)
    m[0, 0] = m[1, 64] = m[2, 120] = True
    words = bits.pack(m, 16).view("<u8")       # two 64-bit words per row
    assert words.tolist() == [[1, 0], [0, 1], [0, 1 << 56]]


def test_every_matrix_round_trips_exactly(small_bank, small_plan):
    ds = bank.open_bank(small_bank)
    assert ds.sizes["hypothesis"] == len(small_plan.hypotheses) == 64
    for i, h in enumerate(small_plan.hypotheses.itertuples(index=False)):
        expected = simulate(small_plan.objects[h.type], small_plan.layout,
                            Motion(h.direction, float(h.speed), float(h.angle), float(h.offset),
                                   small_plan.space.start_position),
                            small_plan.model,
                            np.random.default_rng([small_plan.space.seed, i]))
        got = bank.activation(ds, i)
        assert got.dtype == bool and np.array_equal(got, expected), i
        assert int(ds.n_rows[i]) == expected.shape[0] > 0
    # padding rows are zero
    n = ds.n_rows.values
    bits = ds.bits.values
    assert all(not bits[i, n[i]:].any() for i in range(len(n)))


def test_open_is_lazy_and_selects_by_coordinates(small_bank):
    with dask.config.set(scheduler=_refuse_compute):
        ds = bank.open_bank(small_bank)
        assert isinstance(ds.bits.data, da.Array)
        assert ds.bits.data.chunks[0] == (8,) * 8      # one Dask chunk per store chunk
        for name in bank.COORDS:
            assert name in ds.coords and isinstance(ds[name].data, np.ndarray)
        sel = ds.where((ds.arc == "F") & (ds.speed == 4) & (ds.direction == 1), drop=True)
        assert set(sel.type.values) == {"A388"} and sel.sizes["hypothesis"] == 4
        assert isinstance(sel.bits.data, da.Array)   # still nothing computed
    # and the selection's bits are the same as the full bank's
    idx = sel.hypothesis.values
    assert np.array_equal(sel.bits.values.astype(np.uint8), ds.bits.values[idx])


def _refuse_compute(dsk, keys, **kwargs):
    raise AssertionError("a computation ran")


def test_attributes_hold_the_fingerprint(small_bank, small_plan):
    ds = bank.open_bank(small_bank)
    assert ds.attrs["fingerprint"] == small_plan.fingerprint
    assert set(ds.attrs["fingerprint_parts"]) == {"catalog", "space", "sensor_model",
                                                  "version"}
    assert ds.attrs["fingerprint_parts"]["version"] == f"forward {VERSION}"
    assert ds.attrs["fingerprint_scheme"] == versioning.SCHEME
    assert ds.attrs["space"]["name"] == "small"


def test_the_fingerprint_is_the_version_not_the_source(small_plan, monkeypatch):
    """A refactor keeps the fingerprint; a version bump changes it."""
    again = bank.plan_bank(small_plan.space, load_objects())
    assert again.fingerprint == small_plan.fingerprint
    monkeypatch.setattr(bank, "VERSION", VERSION + 1)
    assert bank.plan_bank(small_plan.space, load_objects()).fingerprint != \
        small_plan.fingerprint


def test_a_bank_of_the_older_scheme_is_refused_with_its_rebuild(small_bank, small_plan,
                                                                tmp_path):
    import shutil

    import zarr
    url = str(tmp_path / "old.zarr")
    shutil.copytree(small_bank, url)
    del zarr.open_group(url, mode="r+").attrs["fingerprint_scheme"]
    for call in (lambda: bank.open_bank(url), lambda: bank.read_header(url),
                 lambda: bank.create_store(url, small_plan)):
        with pytest.raises(versioning.OutdatedStore, match="cavebank bank build .*--overwrite"):
            call()
    bank.create_store(url, small_plan, overwrite=True)       # --overwrite rebuilds it


def test_fingerprint_changes_with_space_and_catalog(objects, small_plan, write_space, tmp_path):
    other = bank.plan_bank(load_space(write_space(noise_level=0.1), objects), objects)
    assert other.fingerprint != small_plan.fingerprint
    files = bank.catalog_files(small_plan.layout)
    changed = tmp_path / files[0].name
    changed.write_text(files[0].read_text() + "\n")
    replanned = bank.plan_bank(small_plan.space, objects, files=[changed, *files[1:]])
    assert replanned.fingerprint != small_plan.fingerprint


def test_existing_store_of_another_space_is_refused(objects, small_bank, write_space):
    other = bank.plan_bank(load_space(write_space(seed=99), objects), objects)
    with pytest.raises(bank.BankMismatch, match="fingerprint"):
        bank.create_store(small_bank, other)


def test_partial_store_is_refused_unless_asked(small_plan, tmp_path):
    url = str(tmp_path / "partial.zarr")
    bank.create_store(url, small_plan)
    bank.build_chunk(3, url, small_plan)
    assert bank.pending_chunks(url) == [0, 1, 2, 4, 5, 6, 7]
    with pytest.raises(bank.BankIncomplete, match="7 of 8 chunks"):
        bank.open_bank(url)
    assert bank.open_bank(url, allow_partial=True).n_rows.values[24:32].min() > 0


def test_storage_chunks_align_with_tasks(small_bank, small_plan):
    import zarr

    root = zarr.open_group(small_bank, mode="r")
    cs = small_plan.space.chunk_size
    assert root["bits"].chunks[0] == cs and root["n_rows"].chunks == (cs,)
    assert root["chunk_done"].chunks == (1,)
    assert root["bits"].shards is None   # no shard spans two tasks' chunks


def test_plain_xarray_opens_a_complete_bank_without_a_warning(small_bank, small_plan):
    import warnings

    import xarray as xr

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ds = xr.open_zarr(small_bank)
    assert list(ds.data_vars) == ["bits"]
    assert set(bank.COORDS) | {"sensor_x", "sensor_y", "sensor_line", "chunk_done"} <= set(
        ds.coords)
    # coordinates written once are one chunk each; those the tasks write are not shared
    for name in ("type", "speed", "offset", "sensor_x", "sensor_line"):
        assert len(ds[name].encoding["chunks"]) == 1 and \
            ds[name].encoding["chunks"][0] == ds[name].size, name
    assert ds["n_rows"].encoding["chunks"] == (small_plan.space.chunk_size,)
    h = small_plan.hypotheses
    assert list(ds["type"].values) == list(h["type"])
    assert np.array_equal(ds["speed"].values, h["speed"].to_numpy())
    layout = small_plan.layout
    assert np.array_equal(ds["sensor_x"].values, layout.xy[:, 0])


def test_a_partial_bank_is_never_consolidated(small_plan, tmp_path):
    url = str(tmp_path / "partial.zarr")
    bank.create_store(url, small_plan)
    bank.build_chunk(0, url, small_plan)
    with pytest.raises(bank.BankIncomplete, match="7 chunks not built"):
        bank.consolidate(url)
    import json
    from pathlib import Path

    assert "consolidated_metadata" not in json.loads((Path(url) / "zarr.json").read_text())


def test_fsspec_url(small_plan):
    url = "memory://cavebank-test/bank.zarr"
    build_in_process(url, small_plan)
    ds = bank.open_bank(url)
    assert np.array_equal(bank.activation(ds, 5).sum(axis=0) > 0,
                          bank.activation(ds, 5).any(axis=0))
    assert int(ds.n_rows.sum()) > 0


def test_overwrite_replaces_only_another_fingerprint(objects, small_plan, write_space, tmp_path):
    url = str(tmp_path / "b.zarr")
    bank.create_store(url, small_plan)
    bank.build_chunk(0, url, small_plan)
    bank.create_store(url, small_plan, overwrite=True)       # same fingerprint: resumed
    assert 0 not in bank.pending_chunks(url)
    other = bank.plan_bank(load_space(write_space(seed=5), objects), objects)
    bank.create_store(url, other, overwrite=True)            # another one: replaced
    assert bank.pending_chunks(url) == list(range(other.n_chunks))


@pytest.fixture(scope="module")
def reporting_bank(objects, tmp_path_factory):
    import yaml

    from tests.conftest import SMALL_SPACE

    doc = {**{k: v for k, v in SMALL_SPACE.items() if k != "noise_level"}, "detection_range_m": 6.0,
           "reporting": {"nT_per_unit": 1400.0, "deadband_nT": 40.0, "noise_nT": 2.0}}
    path = tmp_path_factory.mktemp("space") / "reporting.yaml"
    path.write_text(yaml.safe_dump(doc))
    plan = bank.plan_bank(load_space(path, objects), objects)
    url = str(tmp_path_factory.mktemp("bank") / "reporting.zarr")
    build_in_process(url, plan)
    return url, plan


def test_the_bank_holds_each_cells_coded_deviation(reporting_bank):
    """Beside B(D_S), a bank in nT holds the code of every activated cell's held
    deviation: the simulation's own (simulate_deviation, the same rng), coded."""
    from cavebank import codes
    from cavebank.forward.simulate import simulate_deviation

    url, plan = reporting_bank
    ds = bank.open_bank(url)
    want = np.arange(len(plan.hypotheses))
    got = bank.read_deviation_rows(url, want)
    for i, h in enumerate(plan.hypotheses.itertuples(index=False)):
        m = Motion(h.direction, float(h.speed), float(h.angle), float(h.offset),
                   plan.space.start_position)
        dev = simulate_deviation(plan.objects[h.type], plan.layout, m, plan.model,
                                 np.random.default_rng([plan.space.seed, i]))
        n = int(ds.n_rows[i])
        assert n == dev.shape[0]
        assert np.array_equal(got[i, :n], codes.encode(dev, dev > 0)), i
        assert np.array_equal(got[i, :n] > 0, bank.activation(ds, i)), i
        assert not got[i, n:].any()


def test_the_cells_of_the_deviations_are_those_of_the_padded_rows(reporting_bank):
    """read_deviation_cells, chunk by chunk, equals the cells of read_deviation_rows'
    padded matrices, for some hypotheses across chunks and some sensors."""
    from cavebank import codes
    from cavebank.overlap import CellSet

    url, plan = reporting_bank
    n = len(plan.hypotheses)
    want = np.sort(np.random.default_rng(3).choice(n, size=max(2, n // 3), replace=False))
    sensors = np.arange(bank.read_n_sensors(url)) % 3 == 0
    padded = bank.read_deviation_rows(url, want, sensors)
    ref = CellSet.from_padded(padded, bank.open_bank(url).n_rows.values[want],
                              codes.log_deviation)
    got = bank.read_deviation_cells(url, want, sensors, codes.log_deviation)
    for name in ("row", "value", "start", "n_rows", "square", "total"):
        np.testing.assert_array_equal(getattr(got, name), getattr(ref, name), name)
    assert bank.read_chunk_size(url) < n         # the hypotheses span several chunks


def test_a_bank_without_nT_holds_no_deviations(small_bank):
    with pytest.raises(bank.BankMismatch, match="no deviations"):
        bank.read_deviation_rows(small_bank, np.array([0]))
    with pytest.raises(bank.BankMismatch, match="no deviations"):
        bank.read_deviation_cells(small_bank, np.array([0]))


def test_a_towing_bank_stores_its_towed_hypotheses_as_simulated(objects, tmp_path):
    import yaml

    from cavebank.forward.simulate import simulate_literal
    from cavebank.scene.objects import towed
    from tests.conftest import SMALL_SPACE

    doc = {**SMALL_SPACE, "objects": {"types": ["CRJ9"], "vehicles": ["TUG"]},
           "towed": {"by": "TUG", "speeds_mps": [2.0], "tow_bar_m": 5.0}}
    path = tmp_path / "towing.yaml"
    path.write_text(yaml.safe_dump(doc))
    plan = bank.plan_bank(load_space(path, objects), objects)
    url = str(tmp_path / "towing.zarr")
    build_in_process(url, plan)
    coords = bank.read_coordinates(url)
    assert coords["towed_by"].tolist() == plan.hypotheses["towed_by"].tolist()
    rows = np.flatnonzero(coords["towed_by"] == "TUG")
    assert rows.size == 8 and set(coords["type"][rows]) == {"CRJ9"}
    ds = bank.open_bank(url)
    assert ds["towed_by"].attrs["tow_bar_m"] == 5.0
    crj9 = towed(objects["CRJ9"], objects["TUG"], 5.0)
    for i in rows:
        h = coords.iloc[i]
        m = Motion(int(h.direction), float(h.speed), float(h.angle), float(h.offset),
                   plan.space.start_position)
        rng = np.random.default_rng([plan.space.seed, int(i)])
        expected = simulate_literal(crj9, plan.layout, m, plan.model, rng)
        assert np.array_equal(bank.activation(ds, int(i)), expected), i
        plain = simulate(objects["CRJ9"], plan.layout, m, plan.model,
                         np.random.default_rng([plan.space.seed, int(i)]))
        assert expected.sum() > plain.sum()        # the tug is seen too


def test_a_bank_that_tows_nothing_has_no_towing_coordinate(small_bank):
    import zarr

    assert "towed_by" not in zarr.open_group(small_bank, mode="r")
    assert (bank.read_coordinates(small_bank)["towed_by"] == "").all()
    assert "towed_by" not in bank.open_bank(small_bank).coords
