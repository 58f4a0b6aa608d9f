"""The events store's index against a literal scan of its day groups, and the refusal
of a store of the older fingerprint scheme."""

import pandas as pd
import pytest
import zarr

from cavebank import versioning
from cavebank.inverse import eventstore
from tests.conftest import demo_world_events


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return demo_world_events(tmp_path_factory.mktemp("evstore"), "idx", 3, (8, 10))[1]


def scan(url):
    return eventstore._scan(zarr.open_group(url, mode="r"), eventstore.days(url))


def test_the_index_equals_a_scan_and_follows_new_days(store, tmp_path):
    import shutil
    url = str(tmp_path / "copy.zarr")
    shutil.copytree(store, url)
    day_list = eventstore.days(url)
    assert len(day_list) == 3
    last = zarr.open_group(url, mode="r+")[f"days/{day_list[-1].isoformat()}"]
    last.attrs["complete"] = False                     # a day still being written
    first = eventstore.read_events(url)
    assert set(first["day"]) <= set(day_list[:-1])
    pd.testing.assert_frame_equal(first, scan(url))
    last.attrs["complete"] = True                      # ... completed since
    again = eventstore.read_events(url)
    pd.testing.assert_frame_equal(again, scan(url))
    assert set(again["day"]) == set(day_list) and len(again) > len(first)
    pd.testing.assert_frame_equal(eventstore.read_events(url), again)   # from the index


def test_a_store_of_the_older_scheme_is_refused_with_its_rebuild(store, tmp_path):
    import shutil
    url = str(tmp_path / "old.zarr")
    shutil.copytree(store, url)
    root = zarr.open_group(url, mode="r+")
    del root.attrs["fingerprint_scheme"]
    with pytest.raises(versioning.OutdatedStore, match="cavebank inverse run .*--overwrite"):
        eventstore.read_events(url)
