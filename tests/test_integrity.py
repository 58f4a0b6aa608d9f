"""A truncated or corrupted chunk in each Zarr store is reported naming the store, the
array and the chunk, and never read as data."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import zarr
from hypothesis import given, settings
from hypothesis import strategies as st

from cavebank import integrity
from cavebank.errors import CorruptChunk
from cavebank.forward import bank
from cavebank.forward.hypotheses import load_space
from cavebank.inverse import eventstore
from cavebank.readings import archive
from tests.conftest import demo_world_events


def _flip(path: Path, at: int = 0) -> None:
    b = bytearray(path.read_bytes())
    b[at % len(b)] ^= 0x10
    path.write_bytes(bytes(b))


def _truncate(path: Path) -> None:
    path.write_bytes(path.read_bytes()[: len(path.read_bytes()) // 2])


@pytest.fixture(scope="module")
def stores(tmp_path_factory, objects):
    tmp = tmp_path_factory.mktemp("integrity")
    archive_url, events_url = demo_world_events(tmp, "faults", 2, (6, 8))
    import yaml

    from tests.conftest import SMALL_SPACE
    space = tmp / "space.yaml"
    space.write_text(yaml.safe_dump(SMALL_SPACE))
    plan = bank.plan_bank(load_space(space, objects), objects)
    bank_url = str(tmp / "bank.zarr")
    bank.create_store(bank_url, plan)
    for c in range(plan.n_chunks):
        bank.build_chunk(c, bank_url, plan)
    return {"archive": archive_url, "events": events_url, "bank": bank_url}


@pytest.mark.parametrize("damage", [_flip, _truncate], ids=["flipped", "truncated"])
def test_a_bad_bank_chunk_is_named(stores, tmp_path, damage):
    import shutil
    url = str(tmp_path / "bank.zarr")
    shutil.copytree(stores["bank"], url)
    n_good, _ = bank.read_rows(url, np.arange(4))
    damage(Path(url, "bits", "c", "1", "0", "0"))
    cs = bank.read_chunk_size(url)
    assert np.array_equal(bank.read_rows(url, np.arange(4))[0], n_good)   # chunk 0 is fine
    with pytest.raises(CorruptChunk) as err:
        bank.read_rows(url, np.arange(cs, cs + 2))
    assert err.value.store == url and err.value.array == "bits"
    assert err.value.chunk == "c/1/0/0" and url in str(err.value)


@pytest.mark.parametrize("damage", [_flip, _truncate], ids=["flipped", "truncated"])
def test_a_bad_readings_chunk_is_named(stores, tmp_path, damage):
    import shutil
    url = str(tmp_path / "archive")
    shutil.copytree(stores["archive"], url)
    day = archive.days(url)[1]
    files = sorted(Path(url, "readings.zarr", "days", day.isoformat()).rglob("x/c/*"))
    damage(files[0])
    assert len(archive.read_day(url, archive.days(url)[0])[0]) > 0         # another day reads
    with pytest.raises(CorruptChunk) as err:
        archive.read_day(url, day)
    assert err.value.store == url and err.value.array.endswith("/x")
    assert err.value.chunk == files[0].relative_to(files[0].parent.parent).as_posix()


@pytest.mark.parametrize("damage", [_flip, _truncate], ids=["flipped", "truncated"])
def test_a_bad_events_chunk_is_named(stores, tmp_path, damage):
    import shutil
    url = str(tmp_path / "events.zarr")
    shutil.copytree(stores["events"], url)
    day = eventstore.days(url)[0]
    damage(Path(url, "days", day.isoformat(), "bits", "c", "0", "0"))
    event_id = eventstore.read_events(url)["event_id"].iloc[0]
    with pytest.raises(CorruptChunk) as err:
        eventstore.read_activation(url, event_id)
    assert err.value.array.endswith("/bits") and err.value.chunk == "c/0/0"
    with pytest.raises(CorruptChunk):
        eventstore.read_day_activations(url, day)


@given(at=st.integers(0, 10_000))
@settings(max_examples=25, deadline=None)
def test_no_flipped_bit_is_read_as_data(at):
    """Wherever a bit flips in a checksummed chunk, the read refuses (CRC32C catches
    every single-bit error)."""
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        a = zarr.open_group(f"{d}/s.zarr", mode="w").create_array(
            "v", shape=(64,), chunks=(16,), dtype="f8", compressors=integrity.COMPRESSORS)
        a[:] = np.linspace(0.0, 1.0, 64)
        chunk = Path(d, "s.zarr", "v", "c", "2")
        _flip(chunk, at)
        with pytest.raises(CorruptChunk) as err:
            integrity.read(a, slice(20, 40), store="s")
        assert err.value.chunk == "c/2"
        assert np.array_equal(integrity.read(a, slice(0, 32), store="s"),
                              np.linspace(0.0, 1.0, 64)[:32])
