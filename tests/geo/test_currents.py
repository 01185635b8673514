"""Reading NetCDF currents: layouts, selection, units, land, and what a bad file is told."""

from __future__ import annotations

import numpy as np
import pytest
from driftfleet.schemas.scenario import Scenario
from driftfleet.workers import planning
from driftfleet.workers.geo import currents, world

from tests.geo.helpers import (
    cmems_bytes,
    example,
    hycom_layout,
    scenario_with,
    store_with,
    to_bytes,
)

SHIFT = 4.3
"""Moves the example onto the prime meridian, so 0..360 longitudes wrap inside the region."""


def shifted(ds):  # type: ignore[no-untyped-def]
    # float64 coordinates in both layouts: float32 degrees alone differ by ~1e-6 after a wrap.
    lon = ds["longitude"].values.astype(np.float64) - SHIFT
    return ds.assign_coords(longitude=("longitude", lon, ds["longitude"].attrs))


def shifted_scenario(dataset_id: str, **field: object) -> dict:
    sc = scenario_with(dataset_id, **field)
    sc["region"]["x_min"] -= SHIFT
    sc["region"]["x_max"] -= SHIFT
    sc["obstacles"] = []
    for item in sc["targets"] + sc["vehicles"]:
        item["position"][0] -= SHIFT
    return sc


def test_cmems_and_hycom_layouts_give_the_same_planning_field() -> None:
    ds = shifted(example().cmems_dataset())
    hycom = hycom_layout(ds)
    assert float(hycom["lon"][0]) < 1e-3 and float(hycom["lon"][-1]) > 359
    store, (cmems_id, hycom_id) = store_with(to_bytes(ds), to_bytes(hycom))
    specs = [
        world.planning_spec(Scenario.model_validate(shifted_scenario(i)), store)
        for i in (cmems_id, hycom_id)
    ]
    a, b = (s.field for s in specs)
    assert isinstance(a, planning.GridField) and isinstance(b, planning.GridField)
    assert np.abs(a.u).max() > 0.5, "the jet is in the planning field"
    np.testing.assert_allclose(a.u, b.u, atol=1e-6)
    np.testing.assert_allclose(a.v, b.v, atol=1e-6)
    masks = [next(o for o in s.obstacles if isinstance(o, planning.CellMask)) for s in specs]
    assert masks[0].blocked.any()
    np.testing.assert_array_equal(masks[0].blocked, masks[1].blocked)


def test_variables_found_and_described() -> None:
    with currents.opened(to_bytes(hycom_layout(example().cmems_dataset()))) as ds:
        meta = currents.describe(ds)
    assert (meta["u"], meta["v"]) == ("water_u", "water_v")
    assert meta["depths"] == [10.0, 0.0] and meta["times"][0] == "2024-06-01T00:00:00Z"
    assert meta["shape"] == [37, 49] and meta["bounds"] == [3.9, 42.9, 4.7, 43.5]
    with currents.opened(cmems_bytes()) as ds:
        cm = currents.describe(ds)
    assert (cm["u"], cm["v"]) == ("uo", "vo")


def test_time_and_depth_are_nearest_and_default_first_and_shallowest() -> None:
    with currents.opened(to_bytes(hycom_layout(example().cmems_dataset()))) as ds:
        first = currents.select(ds)
        deep = currents.select(ds, depth=8.0)
        late = currents.select(ds, time="2024-06-01T20:00:00Z")
    j, i = np.unravel_index(np.nanargmax(np.abs(first.u)), first.u.shape)
    assert deep.u[j, i] == pytest.approx(0.5 * first.u[j, i], rel=1e-5)
    assert late.u[j, i] == pytest.approx(1.1 * first.u[j, i], rel=1e-5)  # 10 % stronger at 24 h


def test_land_is_nan_and_blocks_cells_and_still_does_not() -> None:
    store, (dataset_id,) = store_with(cmems_bytes())
    spec = world.planning_spec(Scenario.model_validate(scenario_with(dataset_id)), store)
    mask = next(o for o in spec.obstacles if isinstance(o, planning.CellMask))
    grid = planning.rasterise(spec)
    data = currents.read(cmems_bytes())
    frame = Scenario.model_validate(scenario_with(dataset_id)).frame
    assert frame is not None
    lonlat = frame.to_lonlat(grid.centres)
    assert not data.is_land(lonlat).any(), "no free cell centre is on land"
    # The coast (north) and the island are blocked cells.
    island = frame.to_local(np.array([[4.30, 43.10]]))
    assert mask.contains(island)[0]
    still = world.planning_spec(
        Scenario.model_validate(scenario_with(dataset_id, land="still")), store
    )
    assert not any(
        isinstance(o, planning.CellMask) and o.contains(island)[0] for o in still.obstacles
    )
    assert isinstance(still.field, planning.GridField)
    assert still.field.sample(island)[0] == pytest.approx([0.0, 0.0], abs=1e-9)


def test_netcdf_classic_reads_too() -> None:
    classic = currents.read(cmems_bytes("NETCDF3_CLASSIC"))
    nc4 = currents.read(cmems_bytes())
    np.testing.assert_array_equal(np.isnan(classic.u), np.isnan(nc4.u))
    np.testing.assert_allclose(classic.u, nc4.u, equal_nan=True)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: b"not a netcdf file at all", "not a readable NetCDF file"),
        (
            lambda: to_bytes(example().cmems_dataset().rename({"uo": "a", "vo": "b"}).drop_attrs()),
            "looked for standard_name eastward_sea_water_velocity",
        ),
        (
            lambda: to_bytes(
                example().cmems_dataset().assign(uo=lambda d: d["uo"].assign_attrs(units="knots"))
            ),
            "units 'knots'",
        ),
    ],
)
def test_bad_files_say_what_was_looked_for(make, message: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(currents.DatasetError, match=message):
        currents.info(make(), "x")


def test_global_grid_with_both_0_and_360_reads() -> None:
    ds = example().cmems_dataset()
    lon = np.linspace(0, 360, ds.sizes["longitude"])
    ds = ds.assign_coords(longitude=("longitude", lon, ds["longitude"].attrs))
    data = currents.read(to_bytes(ds))
    # 0 and 360 are one column; the axis wraps around (its first column again at +360), so
    # points between its last and first longitude are interpolated too.
    assert data.lon.size == ds.sizes["longitude"] and data.lon[0] == -180.0
    assert data.lon[-1] == 180.0 and np.array_equal(data.u[:, 0], data.u[:, -1], equal_nan=True)
