"""A dataset field read in time (``"time": "varying"``): every step of the file from the last at
or before ``start_time`` on, each resampled as a single slice is, into one
`planning.TimeVaryingField` with times in seconds after the start; land wherever a node has no
value at any step read. Files as CMEMS and HYCOM write them (xarray, several time steps)."""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import pytest
from driftfleet.schemas.scenario import PlanningInputs, Scenario
from driftfleet.workers import planning
from driftfleet.workers.errors import MissionError
from driftfleet.workers.geo import currents, frames, world
from driftfleet.workers.geo.currents import DatasetError, DatasetTooLargeError
from driftfleet.workers.pipeline.convert import mission_of, planning_inputs

from driftfleet import limits
from tests.geo.helpers import example, hycom_layout, scenario_with, store_with, to_bytes

HOURS = (0.0, 6.0, 12.0, 18.0, 24.0)
"""Time steps of the test files: 2024-06-01 00:00 to 2024-06-02 00:00 UTC, every 6 h."""
SANDBANK = (4.05, 43.0)
"""A node that dries out at the 12 h step only (no value there then)."""


def cmems(hours: tuple[float, ...] = HOURS, sandbank: bool = False) -> Any:
    ds = example().cmems_dataset(hours)
    if sandbank:
        lon = int(np.argmin(np.abs(ds["longitude"].values - SANDBANK[0])))
        lat = int(np.argmin(np.abs(ds["latitude"].values - SANDBANK[1])))
        for name in ("uo", "vo"):
            values = ds[name].values.copy()
            values[hours.index(12.0), :, lat, lon] = np.nan
            ds[name] = (ds[name].dims, values, ds[name].attrs)
    return ds


def varying(dataset_id: str, start: str = "2024-06-01T07:00:00Z", **field: Any) -> dict[str, Any]:
    sc = scenario_with(dataset_id, time="varying", **field)
    sc["start_time"] = start
    sc["grid"]["cell_size"] = 2000  # 24 x 20 cells: quick, still several cells of land
    return sc


def spec_of(scenario: dict[str, Any], store: Any) -> planning.PlanningSpec:
    return world.planning_spec(Scenario.model_validate(scenario), store)


def test_the_steps_from_the_one_before_the_start_on_are_read() -> None:
    with currents.opened(to_bytes(cmems())) as ds:
        series = currents.select_series(ds, None, None, "2024-06-01T07:00:00Z")
        singles = [
            currents.select(ds, time=f"2024-06-01T{h:02.0f}:00:00Z") for h in (6, 12, 18)
        ] + [currents.select(ds, time="2024-06-02T00:00:00Z")]
    # 06:00 is the last step at or before 07:00; then 12:00, 18:00 and the next midnight.
    assert series.seconds == (-3600.0, 18000.0, 39600.0, 61200.0)
    for got, want in zip(series.slices, singles, strict=True):
        np.testing.assert_array_equal(got.u, want.u)
        np.testing.assert_array_equal(got.v, want.v)
        assert got.selected["time"] == want.selected["time"]
    assert series.first.selected["time"] == "2024-06-01T06:00:00Z"
    assert series.first.selected["last_time"] == "2024-06-02T00:00:00Z"


@pytest.mark.parametrize(
    ("start", "seconds"),
    [
        ("2024-06-01T12:00:00Z", (0.0, 21600.0, 43200.0)),  # on a step: that step first
        ("2024-05-31T21:00:00Z", (10800.0, 32400.0, 54000.0, 75600.0, 97200.0)),  # before all
        ("2024-06-01T21:00:00+02:00", (-3600.0, 18000.0)),  # 19:00 UTC
        ("2024-06-02T05:00:00Z", (-18000.0,)),  # after the last step: that one
    ],
)
def test_the_first_step_and_the_seconds_after_the_start(
    start: str, seconds: tuple[float, ...]
) -> None:
    with currents.opened(to_bytes(cmems())) as ds:
        assert currents.select_series(ds, None, None, start).seconds == seconds


@pytest.mark.parametrize("start", ["2024-05-31T17:59:00Z", "2024-06-02T06:01:00Z"])
def test_a_start_more_than_a_step_outside_the_data_is_refused(start: str) -> None:
    with currents.opened(to_bytes(cmems())) as ds, pytest.raises(DatasetError) as err:
        currents.select_series(ds, None, None, start)
    assert err.value.path == ("start_time",) and "outside the dataset's times" in str(err.value)


def test_the_planning_field_is_each_step_resampled_as_one_slice_is() -> None:
    store, (dataset_id,) = store_with(to_bytes(cmems()))
    spec = spec_of(varying(dataset_id), store)
    f = spec.field
    assert isinstance(f, planning.TimeVaryingField)
    assert f.times == (-3600.0, 18000.0, 39600.0, 61200.0)
    for k, instant in enumerate(
        ["2024-06-01T06:00:00Z", "2024-06-01T12:00:00Z", "2024-06-01T18:00:00Z", "2024-06-02"]
    ):
        one = spec_of(
            dict(varying(dataset_id), field=dict(varying(dataset_id)["field"], time=instant)), store
        )
        assert one.field == f.frames[k], k  # bit for bit: the same resampling
        assert _same_masks(one, spec)
    # The jet strengthens by 10 % a day: at 12:00 it is 2.5 % stronger than at 06:00.
    j, i = np.unravel_index(np.argmax(np.abs(f.frames[0].u)), f.frames[0].u.shape)  # type: ignore[union-attr]
    ratio = f.frames[1].u[j, i] / f.frames[0].u[j, i]  # type: ignore[union-attr]
    assert ratio == pytest.approx((1 + 0.1 * 12 / 24) / (1 + 0.1 * 6 / 24), rel=1e-5)


def _same_masks(a: planning.PlanningSpec, b: planning.PlanningSpec) -> bool:
    ma = [o for o in a.obstacles if isinstance(o, planning.CellMask)]
    mb = [o for o in b.obstacles if isinstance(o, planning.CellMask)]
    return len(ma) == len(mb) and all(
        np.array_equal(x.blocked, y.blocked) for x, y in zip(ma, mb, strict=True)
    )


def test_one_step_read_is_the_frozen_field_of_that_step() -> None:
    store, (dataset_id,) = store_with(to_bytes(cmems()))
    late = spec_of(varying(dataset_id, start="2024-06-02T01:00:00Z"), store)
    fixed = spec_of(
        varying(dataset_id)
        | {"field": scenario_with(dataset_id, time="2024-06-02T00:00:00Z")["field"]},
        store,
    )
    assert isinstance(late.field, planning.GridField) and late.field == fixed.field


def test_a_node_without_a_value_at_any_step_is_land_at_every_step() -> None:
    store, (dataset_id,) = store_with(to_bytes(cmems(sandbank=True)))
    series = frames.dataset_series(Scenario.model_validate(varying(dataset_id)), store)
    assert series is not None
    node = (
        series.first.lon.searchsorted(SANDBANK[0] - 1e-6),
        series.first.lat.searchsorted(SANDBANK[1] - 1e-6),
    )
    for s in series.slices:  # dry at 12:00 only in the file, land at every step read
        assert np.isnan(s.u[node[1], node[0]]) and np.isnan(s.v[node[1], node[0]])
    assert series.first.is_land(np.array([SANDBANK]))[0]
    spec = spec_of(varying(dataset_id), store)
    mask = next(o for o in spec.obstacles if isinstance(o, planning.CellMask))
    frame = Scenario.model_validate(varying(dataset_id)).frame
    assert frame is not None
    assert mask.contains(frame.to_local(np.array([SANDBANK])))[0]
    # Read from a start after the dry step, the sandbank is water again.
    after = spec_of(varying(dataset_id, start="2024-06-01T19:00:00Z"), store)
    mask = next(o for o in after.obstacles if isinstance(o, planning.CellMask))
    assert not mask.contains(frame.to_local(np.array([SANDBANK])))[0]


def test_a_target_on_land_at_a_later_step_is_named() -> None:
    store, (dataset_id,) = store_with(to_bytes(cmems(sandbank=True)))
    sc = varying(dataset_id)
    sc["targets"][0]["position"] = list(SANDBANK)
    with pytest.raises(MissionError, match="on land") as err:
        mission_of(Scenario.model_validate(sc), store)
    assert err.value.path == ("targets", 0, "position")


def test_the_hycom_layout_reads_the_same_series() -> None:
    """water_u/water_v in cm/s, longitudes 0..360 (here across the prime meridian), a depth
    axis (the shallowest second), latitudes north to south, several times."""
    shift = 4.3
    ds = cmems()
    ds = ds.assign_coords(
        longitude=(
            "longitude",
            ds["longitude"].values.astype(np.float64) - shift,
            ds["longitude"].attrs,
        )
    )
    hycom = hycom_layout(ds)
    assert float(hycom["lon"][-1]) > 359 and hycom.sizes["time"] == len(HOURS)
    store, ids = store_with(to_bytes(ds), to_bytes(hycom))
    fields = []
    for dataset_id in ids:
        sc = varying(dataset_id)
        sc["region"]["x_min"] -= shift
        sc["region"]["x_max"] -= shift
        sc["obstacles"] = []
        for item in sc["targets"] + sc["vehicles"]:
            item["position"][0] -= shift
        fields.append(spec_of(sc, store).field)
    a, b = fields
    assert isinstance(a, planning.TimeVaryingField) and isinstance(b, planning.TimeVaryingField)
    assert a.times == b.times == (-3600.0, 18000.0, 39600.0, 61200.0)
    for fa, fb in zip(a.frames, b.frames, strict=True):
        assert np.abs(fa.u).max() > 0.5  # type: ignore[union-attr]
        np.testing.assert_allclose(fa.u, fb.u, atol=1e-6)  # type: ignore[union-attr]
        np.testing.assert_allclose(fa.v, fb.v, atol=1e-6)  # type: ignore[union-attr]


def test_the_cache_key_holds_the_start_only_when_read_in_time() -> None:
    store, (dataset_id,) = store_with(to_bytes(cmems()))
    keys = [
        planning_inputs(Scenario.model_validate(varying(dataset_id, start=s)))
        for s in ("2024-06-01T07:00:00Z", "2024-06-01T08:00:00Z", "2024-06-01T09:00:00+02:00")
    ]
    assert keys[0]["start_time"] == "2024-06-01T07:00:00Z"
    assert keys[0] != keys[1] and keys[0] == keys[2]  # 09:00+02:00 is 07:00Z
    fixed = varying(dataset_id)
    fixed["field"]["time"] = "2024-06-01T06:00:00Z"
    assert "start_time" not in planning_inputs(Scenario.model_validate(fixed))
    # A fan-out chunk rebuilds the same field from the key.
    again = world.planning_spec(PlanningInputs.model_validate(keys[0]), store)
    assert again.field == spec_of(varying(dataset_id), store).field


def test_the_mission_is_time_dependent_with_the_files_times() -> None:
    store, (dataset_id,) = store_with(to_bytes(cmems()))
    mission = mission_of(Scenario.model_validate(varying(dataset_id)), store)
    assert mission.time_dependent and mission.field_from_dataset
    assert mission.field_times == (-3600.0, 18000.0, 39600.0, 61200.0)
    fixed = mission_of(Scenario.model_validate(scenario_with(dataset_id)), store)
    assert not fixed.time_dependent and fixed.field_times is None


def test_too_many_steps_are_refused_naming_the_field() -> None:
    with currents.opened(to_bytes(cmems())) as ds, pytest.raises(DatasetTooLargeError) as err:
        currents.select_series(ds, None, None, "2024-06-01T07:00:00Z", max_steps=3)
    assert err.value.path == ("field", "time") and "4 time steps" in str(err.value)


def test_the_steps_together_hold_no_more_nodes_than_one_slice_may(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(currents, "MAX_SLICE_NODES", 37 * 49 * 3)  # one slice fits, not 4
    data = to_bytes(cmems())
    currents.read(data)
    with pytest.raises(DatasetTooLargeError) as err:
        currents.read_series(data, None, None, "2024-06-01T07:00:00Z")
    assert err.value.path == ("field", "time") and "7,252 nodes" in str(err.value)


def test_planning_corners_times_steps_are_bounded(monkeypatch: pytest.MonkeyPatch) -> None:
    store, (dataset_id,) = store_with(to_bytes(cmems()))
    spec_of(varying(dataset_id), store)
    monkeypatch.setattr(limits, "MAX_FIELD_TIME_NODES", 100)
    with pytest.raises(DatasetTooLargeError) as err:
        spec_of(varying(dataset_id, start="2024-06-01T07:30:00Z"), store)
    assert err.value.path == ("field", "time") and "cell_size" in str(err.value)


def test_a_time_axis_that_is_not_instants_or_not_increasing_is_refused() -> None:
    ds = cmems()
    numbers = ds.assign_coords(time=("time", np.arange(len(HOURS), dtype=float), {"axis": "T"}))
    backwards = ds.isel(time=[0, 2, 1, 3, 4])
    for bad, words in ((numbers, "does not hold instants"), (backwards, "does not increase")):
        with (
            currents.opened(to_bytes(bad)) as opened,
            pytest.raises(DatasetError, match=words) as err,
        ):
            currents.select_series(opened, None, None, "2024-06-01T07:00:00Z")
        assert err.value.path == ("field", "time")


def test_a_file_without_a_time_axis_is_a_current_that_does_not_change() -> None:
    ds = cmems().isel(time=0, drop=True)
    store, (dataset_id,) = store_with(to_bytes(ds))
    spec = spec_of(varying(dataset_id), store)
    fixed = spec_of(scenario_with(dataset_id) | {"grid": varying(dataset_id)["grid"]}, store)
    assert isinstance(spec.field, planning.GridField) and spec.field == fixed.field


def test_the_summary_names_the_steps_read() -> None:
    store, (dataset_id,) = store_with(to_bytes(cmems()))
    data = frames.dataset_slice(Scenario.model_validate(varying(dataset_id)), store)
    assert data is not None
    assert data.selected == {
        "u": "uo",
        "v": "vo",
        "time": "2024-06-01T06:00:00Z",
        "depth": pytest.approx(0.494025),
        "last_time": "2024-06-02T00:00:00Z",
    }


def test_copies_are_independent() -> None:
    """The series' land is applied to its own slices, never to the single-slice cache."""
    store, (dataset_id,) = store_with(to_bytes(cmems(sandbank=True)))
    frames.dataset_series(Scenario.model_validate(varying(dataset_id)), store)
    at_six = scenario_with(dataset_id, time="2024-06-01T06:00:00Z")
    one = frames.dataset_slice(Scenario.model_validate(copy.deepcopy(at_six)), store)
    assert one is not None and not one.is_land(np.array([SANDBANK]))[0]


def test_the_api_takes_an_uploaded_file_read_in_time() -> None:
    from driftfleet.service.app import create_app
    from driftfleet.service.settings import Settings
    from fastapi.testclient import TestClient

    with TestClient(create_app(Settings(redis_url=None))) as client:
        upload = client.post(
            "/v1/datasets",
            content=to_bytes(hycom_layout(cmems())),
            headers={"Content-Type": "application/x-netcdf"},
        )
        assert upload.status_code == 201, upload.text
        meta = upload.json()
        assert meta["times"] == [f"2024-06-01T{h:02.0f}:00:00Z" for h in HOURS[:-1]] + [
            "2024-06-02T00:00:00Z"
        ]
        scenario = varying(meta["id"])
        assert client.post("/v1/jobs", json={"scenario": scenario}).status_code == 202
        del scenario["start_time"]
        refused = client.post("/v1/jobs", json={"scenario": scenario})
        assert refused.status_code == 422
        assert refused.json()["path"] == ["scenario", "start_time"]
