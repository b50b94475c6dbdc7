"""Samples made the way Table 1's were: samples 1-2 at 5 MPa beside the shipped 30 MPa ones."""

import numpy as np
import pytest

from refdem.data.experiment import TABLE1
from refdem.samples import loose_packing, paper_loose, paper_snapshots
from refdem.samples.route import (
    LOW_PRESSURE,
    ROUTE,
    low_pressure_snapshots,
    make_route_snapshots,
    route_snapshots,
)

#: The hot press lands exactly on the target porosity (the punch position fixes it).
LANDING_RTOL = 1e-12


def test_route_matches_table1():
    assert [sample for sample, *_ in ROUTE] == [1, 2, 3, 4]
    assert [porosity for *_, porosity in ROUTE] == [m.porosity for m in TABLE1]
    assert [pressure for _, _, pressure, _ in ROUTE] == [5e6, 5e6, 30e6, 30e6]


def test_shipped_low_pressure_samples():
    low = low_pressure_snapshots()
    loose = paper_loose()
    for packing, (sample, temperature, pressure, porosity) in zip(low, ROUTE, strict=False):
        assert packing.porosity() == pytest.approx(porosity, rel=LANDING_RTOL)
        assert packing.metadata["punch_pressure"] == pressure == LOW_PRESSURE
        assert packing.metadata["route"]["sample"] == sample
        assert packing.metadata["route"]["temperature_C"] == temperature
        np.testing.assert_array_equal(packing.radii, loose.radii)  # same powder
    four = route_snapshots()
    shipped = paper_snapshots()
    assert four[2] == shipped[2] and four[3] == shipped[3]
    assert [p.metadata["punch_pressure"] for p in four] == [5e6, 5e6, 30e6, 30e6]
    # the low pressure grows larger necks: more overlap volume, so a higher union porosity
    for a, b in zip(low, shipped[:2], strict=True):
        assert a.metadata["porosity_union"] > b.metadata["porosity_union"]


def test_make_route_snapshots_on_a_small_loose_packing():
    loose = loose_packing(n=300, density=0.6, seed=5)
    pressed = make_route_snapshots(loose=loose)
    assert [p.porosity() for p in pressed] == pytest.approx([0.216, 0.164], rel=LANDING_RTOL)
    assert all(p.metadata["parameters"]["pressure"] == LOW_PRESSURE for p in pressed)
    assert pressed[0].metadata["recipe"]["porosities"] == [0.216, 0.164]


@pytest.mark.parametrize("changed", [False, True])
def test_route_script_check_prints_the_arithmetic(monkeypatch, capsys, changed):
    """scripts/make_route_snapshots.py --check says identical or DIFFERENT, and on what arithmetic."""
    import importlib.util
    import pathlib

    import refdem.samples.route as route
    from refdem.samples.platform import ROUTE_ENVIRONMENT, environment_line

    shipped = low_pressure_snapshots()
    first = shipped[0]
    if changed:  # one ulp of one radius, as another CPU's press gives
        first = type(first)(first.centers, np.nextafter(first.radii, 1.0), first.domain,
                            metadata=first.metadata)
    made = [first, shipped[1]]
    monkeypatch.setattr(route, "make_route_snapshots", lambda progress=None: made)
    path = pathlib.Path(__file__).parents[1] / "scripts" / "make_route_snapshots.py"
    spec = importlib.util.spec_from_file_location("make_route_snapshots", path)
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    assert script.main(["--check"]) == (1 if changed else 0)
    out, err = capsys.readouterr()
    assert ("DIFFERENT from the shipped" in out) is changed
    assert ("identical to the shipped 5 MPa samples" in out) is not changed
    assert f"this run's arithmetic: {environment_line()}" in out
    assert (f"the shipped 5 MPa files were made on {ROUTE_ENVIRONMENT}" in err) is changed
