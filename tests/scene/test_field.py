"""Sensor layouts: the paper's field, a second field, validation."""

import numpy as np
import pytest

from cavebank.errors import CatalogError
from cavebank.scene.field import load_layout


def test_paper_field(paper):
    assert paper.n_sensors == 121
    lines, counts = np.unique(paper.line, return_counts=True)
    assert dict(zip(lines.tolist(), counts.tolist(), strict=True)) == {
        "along": 68, "perpendicular": 53}
    # sensors 1 m apart along each line
    along = np.sort(paper.xy[paper.line == "along", 0])
    assert np.diff(along) == pytest.approx(1.0)


def test_second_layout_is_different():
    twin = load_layout("twin-gate")
    assert twin.n_sensors == 82


def _write(tmp_path, rows, header="sensor_id,x_m,y_m,line"):
    p = tmp_path / "layout.csv"
    p.write_text("\n".join([header, *rows]) + "\n")
    return p


def test_duplicate_sensor_id_names_file_record_field(tmp_path):
    p = _write(tmp_path, ["S1,0,0,along", "S2,1,0,along", "S1,2,0,along"])
    with pytest.raises(CatalogError) as err:
        load_layout(p)
    e = err.value
    assert e.path == str(p) and e.record == "line 4 (S1)" and e.field == "sensor_id"
    assert "duplicate" in str(err.value) and "line 2" in str(err.value)


@pytest.mark.parametrize("rows,field", [
    (["S1,0,zero,along"], "y_m"),
    (["S1,0,nan,along"], "y_m"),
    ([",0,0,along"], "sensor_id"),
    (["S1,0,0,"], "line"),
    (["S1,0,0,along", "S2,0,0,along"], "x_m"),
])
def test_bad_layout_records(tmp_path, rows, field):
    with pytest.raises(CatalogError) as err:
        load_layout(_write(tmp_path, rows))
    assert err.value.field == field


def test_missing_column(tmp_path):
    with pytest.raises(CatalogError) as err:
        load_layout(_write(tmp_path, ["S1,0,0"], header="sensor_id,x_m,y_m"))
    assert err.value.record == "header" and err.value.field == "line"
