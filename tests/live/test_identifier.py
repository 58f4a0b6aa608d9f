"""The live identifier's per-event pieces against the batch path's."""

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from hypothesis import given, settings
from hypothesis import strategies as st

from cavebank.identify.combination import class_distances_reference
from cavebank.live.identifier import event_class_distances


@settings(max_examples=60, deadline=None)
@given(pairs=st.lists(st.tuples(st.integers(0, 19), st.integers(0, 60)), max_size=40),
       n_classes=st.integers(1, 6), seed=st.integers(0, 9))
def test_one_events_best_distance_and_votes_per_class_are_the_score_files(tmp_path_factory, pairs,
                                                                n_classes, seed):
    rng = np.random.default_rng(seed)
    codes = {"arc": rng.integers(-1, n_classes, 20), "type": rng.integers(0, n_classes, 20)}
    sizes = {"arc": n_classes, "type": n_classes}
    hyps = np.array([h for h, _ in pairs], dtype=np.int64)
    dist = np.array([d for _, d in pairs], dtype=np.int32)
    f = tmp_path_factory.mktemp("scores") / "block-0000.parquet"
    pq.write_table(pa.table({"event_id": pa.array(["e"] * len(pairs), pa.string()),
                             "hypothesis": pa.array(hyps.astype(np.int32)),
                             "distance": pa.array(dist)}), f)
    k = int(rng.integers(1, 12))
    want, want_votes = class_distances_reference([f], ["e"], codes, sizes, k)
    got, votes = event_class_distances(hyps, dist, codes, sizes, k)
    for t in codes:
        assert np.array_equal(got[t], want[t]), t
        assert np.array_equal(votes[t], want_votes[t]), t
