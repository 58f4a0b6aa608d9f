"""Detection carried across pieces equals the batch path's detection of the whole day:
the same events, in the same order, described bit for bit."""

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cavebank.inverse.events import detect_events
from cavebank.inverse.run import describe
from cavebank.live.stream import DetectionStream, day_of, rest_baseline
from cavebank.readings import archive
from cavebank.scene.field import load_layout
from cavebank.settings import CATALOG, inverse_settings
from tests.conftest import demo_world_archive

LIVE = inverse_settings(CATALOG / "inverse-live.yaml")


@pytest.fixture(scope="module")
def two_days(tmp_path_factory):
    url, _ = demo_world_archive(tmp_path_factory.mktemp("w"), "stream", 2, (30, 40))
    first, second = archive.days(url)
    return archive.read_day(url, first), archive.read_day(url, second), \
        load_layout(archive.layout_name(url))


def _batch(day, previous, layout):
    t, s, xyz = day
    found = detect_events(t, s, xyz, layout, LIVE, previous)
    return found.events, describe(found.events, t, s, xyz, found.deviation, found.baseline,
                                  layout, LIVE)


def _live(day, previous, layout, cuts):
    """The stream's events of a day pushed in pieces cut at the shares ``cuts``."""
    t, s, xyz = day
    stream = DetectionStream(layout, LIVE, archive_day(t),
                             None if previous is None else rest_baseline(previous[1],
                                                                         previous[2],
                                                                         layout.n_sensors))
    out = []
    bounds = sorted({0, t.size, *[int(c * t.size) for c in cuts]})
    for a, b in zip(bounds, bounds[1:], strict=False):
        out += stream.push(t[a:b], s[a:b], xyz[a:b], float(a))
    return out + stream.end_day()


def archive_day(t):
    return day_of(int(t[0]))


def _same(given, events, d):
    final = [f for f in given if not f.provisional]
    assert [f.index for f in final] == list(range(len(events)))
    for f, e in zip(final, events, strict=True):
        assert (f.event.t_start, f.event.t_end) == (e.t_start, e.t_end)
        assert np.array_equal(f.event.points, e.points)
    for field in dataclasses.fields(d):
        want = getattr(d, field.name)
        got = [getattr(f.description, field.name) for f in final]
        if isinstance(want, list):
            got = [x for g in got for x in g]
            assert len(got) == len(want)
            for a, b in zip(got, want, strict=True):
                assert np.array_equal(a, b, equal_nan=True), field.name
        else:
            assert np.array_equal(np.concatenate(got) if got else want[:0], want,
                                  equal_nan=True), field.name


@settings(max_examples=6, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cuts=st.lists(st.floats(0, 1), min_size=1, max_size=40))
def test_pieces_give_the_batch_events_of_the_day(two_days, cuts):
    first, second, layout = two_days
    events, d = _batch(second, first, layout)
    assert len(events) > 10
    _same(_live(second, first, layout, cuts), events, d)


def test_a_first_day_without_a_day_before_waits_for_each_sensors_first_readings(two_days):
    first, _, layout = two_days
    events, d = _batch(first, None, layout)
    _same(_live(first, None, layout, [0.1, 0.5, 0.9]), events, d)


def test_an_event_waits_for_fusion_then_is_given_once(two_days):
    first, second, layout = two_days
    t, s, xyz = second
    events, _ = _batch(second, first, layout)
    stream = DetectionStream(layout, LIVE, archive_day(t),
                             rest_baseline(first[1], first[2], layout.n_sensors))
    e = events[len(events) // 2]
    gap = LIVE.fusion.event_gap_s * 1e9
    # readings up to just past the event's end: not final (a continuation could start)
    upto = int(np.searchsorted(t, e.t_end + 2 * 10**9))
    given = [f.event.t_start for f in stream.push(t[:upto], s[:upto], xyz[:upto], 0.0)
             if not f.provisional]
    assert e.t_start not in given
    # every reading to the day's end: given exactly once
    rest = stream.push(t[upto:], s[upto:], xyz[upto:], 1.0) + stream.end_day()
    assert [f.event.t_start for f in rest if not f.provisional].count(e.t_start) == 1
    assert t[upto - 1] < e.t_end + gap       # the first push ended inside fusion's window


def test_readings_out_of_order_and_the_day_baseline_are_refused(two_days):
    first, second, layout = two_days
    t, s, xyz = second
    stream = DetectionStream(layout, LIVE, archive_day(t))
    stream.push(t[10:20], s[10:20], xyz[10:20], 0.0)
    with pytest.raises(ValueError, match="not after the latest held"):
        stream.push(t[:5], s[:5], xyz[:5], 0.0)
    with pytest.raises(ValueError, match="previous_day"):
        DetectionStream(layout, inverse_settings(), archive_day(t))


def test_provisional_events_come_first_and_match_the_final_unless_a_continuation_joined(
        two_days):
    first, second, layout = two_days
    given = _live(second, first, layout, list(np.linspace(0, 1, 400)))
    final = {f.event_id: (i, f) for i, f in enumerate(given) if not f.provisional}
    early = [(i, f) for i, f in enumerate(given) if f.provisional]
    assert early
    for at, p in early:
        before, f = final[p.event_id]
        assert at < before
        if p.event.t_end == f.event.t_end:
            assert np.array_equal(p.event.points, f.event.points)
            assert np.array_equal(p.description.matrices[0], f.description.matrices[0])
            assert np.array_equal(p.description.features, f.description.features)
        else:       # a continuation joined it: the final event holds the provisional one
            assert p.event.t_start == f.event.t_start and p.event.t_end < f.event.t_end
            assert np.isin(p.event.points, f.event.points).all()
