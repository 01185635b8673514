"""Currents that change in time with every other feature (issue 26, "features meet"): frame x
time-varying field x constraint x algorithm x output through the HTTP API on the embedded
executor, each case a tiny scenario (three targets, two vehicles, 400 cells).

The cases form a pairwise covering array (`tests/helpers/covering.py`), as in
`tests/test_combinations.py`. Each case gives a valid answer or the named 4xx its combination
is expected to give, never a 5xx. A valid answer is a mission planned in time
(`summary.time_dependent`) whose reported objective is what its routes take: the sum of the
route durations (the latest finish for the makespan), prizes lost included; each route's
waypoint ETAs increase, its legs chain (arrival = set-off + leg, departure = arrival + wait +
service) and it finishes at its last ETA, at its recovery point when it has one; windows and
endurances hold; the summary warns exactly when the mission outlasts the current's last time;
GPX validates against the GPX 1.1 XSD and carries times when the mission has a start_time;
QGroundControl plans pass QGroundControl's loader rules.

Then: a field whose frames are all equal against the frozen field, a field with one time
against no times (bit for bit).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator
from datetime import datetime, timedelta
from functools import lru_cache
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pytest
from driftfleet.schemas.frames import Frame
from driftfleet.schemas.result import FeatureCollection, Summary
from driftfleet.service.app import create_app
from driftfleet.service.settings import Settings
from driftfleet.workers.outputs.map_layers import map_layers
from fastapi.testclient import TestClient

import driftfleet
from driftfleet.plot import draw
from tests.export_checks import assert_valid_gpx, assert_valid_qgc_plan
from tests.geo.helpers import example, to_bytes
from tests.helpers.covering import every_pair, pairs_of, pairwise
from tests.helpers.processes import wait_status

FRAMES = ("local", "origin", "EPSG:4326")
FIELDS = ("uniform", "linear", "grid", "dataset")
CONSTRAINTS = (
    "none",
    "ends",
    "service",
    "endurance",
    "windows",
    "launch",
    "prizes",
    "makespan",
)
ALGORITHMS = ("dtaa", "greedy", "ga", "exact", "hgs")
OUTPUTS = ("geojson", "summary", "gpx", "qgc", "map", "plot")
FACTORS = (FRAMES, FIELDS, CONSTRAINTS, ALGORITHMS, OUTPUTS)

ORIGIN = (4.05, 43.15)
LOCAL_SIZE = 2000.0
GEO_BOX = (4.05, 43.15, 4.08, 43.17)
START = "2024-06-01T00:00:00Z"
SERVICE_S = 60.0
ENDURANCE_S = 4000.0
EARLIEST_S = 900.0
"""T3 opens late: a vehicle that comes sooner waits."""
LATEST_S = 20_000.0
"""T1 closes, but late enough for every plan."""
RELEASE_S = 600.0
"""V2's launch time."""
PRIZES = {"T1": 50.0, "T3": 1e5}
"""Skipping T1 costs little (it may be skipped), T3 much (it is served)."""
TARGETS = (("T1", (0.2, 0.7), ["A"]), ("T2", (0.7, 0.3), ["A", "B"]), ("T3", (0.55, 0.55), ["B"]))
VEHICLES = (("V1", (0.1, 0.1), "A", 1.0), ("V2", (0.3, 0.4), "B", 1.5))
END = (0.5, 0.9)
OBSTACLE = ((0.4, 0.45), (0.62, 0.8))
OPTIONS = {"ga": {"generations": 5, "population": 12}, "hgs": {"time_limit": 0.2}}

UNIFORM_TIMES = (0.0, 600.0, 1800.0)
LINEAR_TIMES = (0.0, 1500.0, 6000.0)
GRID_TIMES = (0.0, 1200.0, 2400.0)
DATA_STEPS_MIN = (0, 5, 10, 15)
"""The dataset's time steps, minutes after START: every mission outlasts its 900 s."""
LAST_TIME = {
    "uniform": UNIFORM_TIMES[-1],
    "linear": LINEAR_TIMES[-1],
    "grid": GRID_TIMES[-1],
    "dataset": 60.0 * DATA_STEPS_MIN[-1],
}


class Case(NamedTuple):
    frame: str
    field: str
    constraint: str
    algorithm: str
    output: str

    @property
    def id(self) -> str:
        return "-".join(self)

    @property
    def start_time(self) -> bool:
        """Whether the scenario has a start_time: a dataset read in time needs one; origin
        cases go without, so GPX is checked both with times and without."""
        return self.field == "dataset" or self.frame != "origin"


def _instant(seconds: float) -> str:
    at = datetime(2024, 6, 1) + timedelta(seconds=seconds)
    return at.isoformat(timespec="seconds") + "Z"


def _when(case: Case, seconds: float) -> float | str:
    """A time of the scenario: seconds after the start, or an RFC 3339 instant when the
    scenario has a start_time (0 stays a number, so a field's times mix both forms)."""
    return _instant(seconds) if case.start_time and seconds > 0 else seconds


def _place(case: Case, fx: float, fy: float) -> list[float]:
    """A point given as fractions of the region, in the case's frame."""
    if case.frame == "EPSG:4326":
        x0, y0, x1, y1 = GEO_BOX
        return [round(x0 + fx * (x1 - x0), 6), round(y0 + fy * (y1 - y0), 6)]
    return [fx * LOCAL_SIZE, fy * LOCAL_SIZE]


def _field(case: Case, dataset_id: str) -> dict[str, Any]:
    if case.field == "uniform":
        return {
            "kind": "uniform",
            "times": [_when(case, t) for t in UNIFORM_TIMES],
            "velocity": [[0.2, -0.1], [-0.3, 0.2], [0.1, 0.3]],
        }
    if case.field == "linear":
        return {
            "kind": "linear",
            "times": [_when(case, t) for t in LINEAR_TIMES],
            "gradient": [
                [[1e-4, 0.0], [0.0, -1e-4]],
                [[0.0, 2e-4], [-2e-4, 0.0]],
                [[0.0, 0.0], [0.0, 0.0]],
            ],
            "offset": [[0.1, 0.0], [0.0, 0.2], [-0.3, 0.1]],
        }
    if case.field == "grid":
        n = 5
        return {
            "kind": "grid",
            "origin": [0, 0],
            "spacing": LOCAL_SIZE / (n - 1),
            "times": [_when(case, t) for t in GRID_TIMES],
            "u": [[[a * 0.05 * j for _ in range(n)] for j in range(n)] for a in (1, -2, 0.5)],
            "v": [[[-a * 0.05 * i for i in range(n)] for _ in range(n)] for a in (1, 3, -1)],
        }
    return {"kind": "dataset", "id": dataset_id, "time": "varying"}


def scenario(case: Case, dataset_id: str) -> dict[str, Any]:
    sc: dict[str, Any] = {"name": case.id, "grid": {"cell_size": 100}}
    if case.start_time:
        sc["start_time"] = START
    if case.frame == "EPSG:4326":
        sc["crs"] = "EPSG:4326"
        x0, y0, x1, y1 = GEO_BOX
        sc["region"] = {"x_min": x0, "y_min": y0, "x_max": x1, "y_max": y1}
    else:
        sc["region"] = {"x_min": 0, "y_min": 0, "x_max": LOCAL_SIZE, "y_max": LOCAL_SIZE}
        if case.frame == "origin":
            sc["origin"] = list(ORIGIN)
    sc["targets"] = [{"id": t, "position": _place(case, *p), "demands": d} for t, p, d in TARGETS]
    sc["vehicles"] = [
        {"id": v, "position": _place(case, *p), "capability": c, "speed": s}
        for v, p, c, s in VEHICLES
    ]
    targets, vehicles = sc["targets"], sc["vehicles"]
    if case.constraint == "ends":
        for v in vehicles:
            v["end"] = _place(case, *END)
    elif case.constraint == "service":
        targets[1]["service_time"] = SERVICE_S
    elif case.constraint == "endurance":
        for v in vehicles:
            v["endurance"] = ENDURANCE_S
    elif case.constraint == "windows":
        targets[0]["time_window"] = [None, _when(case, LATEST_S)]
        targets[2]["time_window"] = [_when(case, EARLIEST_S), None]
    elif case.constraint == "launch":
        vehicles[1]["available_from"] = _when(case, RELEASE_S)
    elif case.constraint == "prizes":
        for t in targets:
            if t["id"] in PRIZES:
                t["prize"] = PRIZES[t["id"]]
    (ox0, ox1), (oy0, oy1) = OBSTACLE
    a, b = _place(case, ox0, oy0), _place(case, ox1, oy1)
    sc["obstacles"] = [{"kind": "rectangle", "x": [a[0], b[0]], "y": [a[1], b[1]]}]
    sc["field"] = _field(case, dataset_id)
    return sc


def request_of(case: Case, dataset_id: str) -> dict[str, Any]:
    body: dict[str, Any] = {
        "scenario": scenario(case, dataset_id),
        "algorithm": case.algorithm,
        "seed": 0,
        "options": OPTIONS.get(case.algorithm, {}),
    }
    if case.constraint == "makespan":
        body["objective"] = "makespan"
    return body


def expected_refusal(case: Case) -> tuple[str, int, str, list[str]] | None:
    """(stage, status, code, path prefix) of the refusal the combination must give; the
    scenario is validated before the algorithm is matched to it."""
    if case.frame == "EPSG:4326" and case.field in ("linear", "grid"):
        return ("submit", 422, "invalid_input", ["scenario", "field"])  # local metres
    if case.frame == "local" and case.field == "dataset":
        return ("submit", 422, "invalid_input", ["scenario", "field"])  # needs the Earth
    if case.algorithm == "ga" and case.constraint != "none":
        # ga honours no mission constraint, in time as frozen.
        where = ["objective"] if case.constraint == "makespan" else ["algorithm"]
        return ("submit", 422, "invalid_input", where)
    if case.frame == "local" and case.output in ("gpx", "qgc"):
        return ("result", 409, "export_unavailable", [])  # exports need the Earth
    return None


def runs(case: tuple[str, ...]) -> bool:
    """Whether a case runs to an answer in every part (no refusal stands in for it)."""
    return expected_refusal(Case(*case)) is None


CASES = [
    *(Case(*c) for c in pairwise(FACTORS, valid=runs)),
    # Recovery points exported with each time-varying field (grid and uniform are above).
    Case("origin", "linear", "ends", "exact", "qgc"),
    Case("EPSG:4326", "dataset", "ends", "exact", "gpx"),
    Case("EPSG:4326", "uniform", "ends", "greedy", "qgc"),
]


# --- the dataset: currents as CMEMS writes them, several time steps ---------------------------


def cmems_in_time() -> Any:
    """A CMEMS-layout dataset (`examples/make_geo_example.py`'s variables, attributes and
    axes) over the test region, every 5 minutes from START for 15 minutes: a current of
    0.3 m/s turning a quarter turn per step, with a little shear."""
    ds = example().cmems_dataset(tuple(float(h) for h in range(len(DATA_STEPS_MIN))))
    ds = ds.sel(longitude=slice(4.0, 4.14), latitude=slice(43.1, 43.22))
    lat = np.broadcast_to(ds["latitude"].values[:, None], (ds.latitude.size, ds.longitude.size))
    u, v = [], []
    for k in range(len(DATA_STEPS_MIN)):
        angle = k * np.pi / 2
        shear = 1.0 + 2.0 * (lat - 43.1)
        u.append(0.3 * np.cos(angle) * shear)
        v.append(0.3 * np.sin(angle) * shear)
    for name, values in (("uo", u), ("vo", v)):
        data = np.asarray(values, dtype=np.float32)[:, None]
        ds[name] = (ds[name].dims, data, ds[name].attrs)
    times = [np.datetime64("2024-06-01T00:00:00") + np.timedelta64(m, "m") for m in DATA_STEPS_MIN]
    ds = ds.assign_coords(time=("time", np.array(times), ds["time"].attrs))
    ds["time"].encoding = {"units": "hours since 1950-01-01", "dtype": "float64"}
    return ds


@pytest.fixture(scope="module")
def client() -> Iterator[TestClient]:
    with TestClient(create_app(Settings(redis_url=None))) as c:
        yield c


@lru_cache(maxsize=1)
def _dataset(client: TestClient) -> str:
    answer = client.post(
        "/v1/datasets",
        content=to_bytes(cmems_in_time()),
        headers={"Content-Type": "application/x-netcdf"},
    )
    assert answer.status_code == 201, answer.text
    assert len(answer.json()["times"]) == len(DATA_STEPS_MIN)
    return str(answer.json()["id"])


def _named_error(answer: Any, status: int, code: str, path: list[str]) -> None:
    assert answer.status_code == status, answer.text
    body = answer.json()
    assert body["code"] == code and body["message"], body
    assert body.get("path", [])[: len(path)] == path, body


# --- the checks -----------------------------------------------------------------------------


def _to_result_frame(case: Case, point: list[float]) -> list[float]:
    if case.frame == "origin":
        return [float(x) for x in Frame(*ORIGIN).to_lonlat([point])[0]]
    return point


def _seconds(value: float | str | None) -> float | None:
    if value is None or isinstance(value, int | float):
        return value
    at = datetime.fromisoformat(value.replace("Z", "+00:00")).replace(tzinfo=None)
    return (at - datetime(2024, 6, 1)).total_seconds()


def _check_route(case: Case, sc: dict[str, Any], feature: dict[str, Any]) -> float:
    """One route: increasing ETAs, chained legs, its finish, its end point, its window and
    endurance. Returns its finish (seconds after the start)."""
    p = feature["properties"]
    eta = np.asarray(p["eta"], dtype=float)
    line = feature["geometry"]["coordinates"]
    line = line if feature["geometry"]["type"] == "LineString" else [line]
    assert len(eta) == len(p["heading_deg"]) == len(line)
    steps = np.diff(eta)
    moves = np.array([math.dist(a, b) > 0 for a, b in itertools.pairwise(line)])
    assert (steps >= 0).all(), eta
    assert (steps[moves] > 0).all(), "the ETA increases wherever the vehicle moves"
    vehicle = next(v for v in sc["vehicles"] if v["id"] == p["vehicle"])
    release = _seconds(vehicle.get("available_from")) or 0.0
    # It sets off at its launch time (the first waypoint's ETA is when it leaves: later if it
    # holds station there first).
    assert release - 1e-6 <= eta[0] <= (p["arrival"][0] if p["targets"] else eta[0])
    # The legs chain: arrival = set-off + leg (holds included), departure = arrival + wait +
    # service; the route finishes at its last ETA, after the final leg when it has an end.
    targets = {t["id"]: t for t in sc["targets"]}
    clock = release
    for k, t in enumerate(p["targets"]):
        assert p["arrival"][k] == pytest.approx(clock + p["leg_times"][k], abs=1e-6)
        service = targets[t].get("service_time", 0.0)
        assert p["departure"][k] == pytest.approx(
            p["arrival"][k] + p["waits"][k] + service, abs=1e-6
        )
        earliest, latest = (_seconds(x) for x in (targets[t].get("time_window") or [None, None]))
        begin = p["arrival"][k] + p["waits"][k]
        if earliest is not None:
            assert begin >= earliest - 1e-6, (t, begin)
            assert p["waits"][k] == pytest.approx(max(0.0, earliest - p["arrival"][k]), abs=1e-6)
        if latest is not None:
            assert begin <= latest + 1e-6, (t, begin)
        clock = p["departure"][k]
    if "end" in vehicle:
        assert len(p["leg_times"]) == len(p["targets"]) + 1
        clock += p["leg_times"][-1]
        end = _to_result_frame(case, vehicle["end"])
        tolerance = 1e-3 if case.frame == "local" else 1e-6
        assert math.dist(line[-1], end) < tolerance, (line[-1], end)
        assert eta[-1] == pytest.approx(clock, abs=1e-6), "the last ETA is the route's finish"
    else:
        # An open route's last waypoint is its last target, timed at the arrival as every
        # target's joint is (`outputs.schedule.shifted_eta`); the route finishes after the
        # wait and service there.
        assert len(p["leg_times"]) == len(p["targets"])
        assert eta[-1] == pytest.approx(p["arrival"][-1], abs=1e-6)
    assert p["travel_time"] == pytest.approx(clock - release, abs=1e-6)
    if "endurance" in vehicle:
        assert p["travel_time"] <= vehicle["endurance"] + 1e-6
    if case.start_time:
        instants = [_seconds(x) for x in p["eta_utc"]]
        np.testing.assert_allclose(instants, eta, atol=1e-3)
    else:
        assert p.get("eta_utc") is None
    return clock


def _check_result(case: Case, sc: dict[str, Any], fc: dict[str, Any]) -> None:
    FeatureCollection.model_validate(fc)
    s = fc["summary"]
    Summary.model_validate(s)
    assert s["time_dependent"] is True
    assert s["crs"] == ("local" if case.frame == "local" else "EPSG:4326")
    assert s["start_time"] == (START if case.start_time else None)
    routes = [
        f
        for f in fc["features"]
        if f["properties"]["role"] == "route" and f["properties"]["targets"]
    ]
    assert routes, "some vehicle has a route"
    finishes = [_check_route(case, sc, feature) for feature in routes]
    durations = [f["properties"]["travel_time"] for f in routes]
    # The objective is what the routes take (the replayed legs), prizes lost included.
    assert s["total_time"] == pytest.approx(sum(durations), rel=1e-9)
    assert s["makespan"] == pytest.approx(max(finishes), rel=1e-9)
    chosen = s["makespan"] if case.constraint == "makespan" else s["total_time"]
    assert s["objective"] == pytest.approx(chosen + s["prizes_lost"], rel=1e-9)
    assert s["objective_kind"] == ("makespan" if case.constraint == "makespan" else "total_time")
    assert s["lower_bound"] <= s["objective"] * (1 + 1e-9)
    prizes = {t["id"]: t.get("prize") for t in sc["targets"]}
    assert all(prizes[t] is not None for t in s["skipped"])
    assert s["prizes_lost"] == pytest.approx(sum(prizes[t] for t in s["skipped"]))
    visited = {t for f in routes for t in f["properties"]["targets"]}
    assert visited | set(s["skipped"]) == set(prizes)
    model = s["time_model"]
    assert set(model) == {
        "departures",
        "horizon_s",
        "lines_computed",
        "lines_reused",
        "model_objective",
    }
    assert model["departures"] >= 2
    assert 0 < model["horizon_s"] <= LAST_TIME[case.field] + 1e-6
    assert model["lines_computed"] + model["lines_reused"] > 0
    assert model["model_objective"] > 0
    assert s["runtime_s"]["cache_bytes"] > 0  # the lines in time, in the executor's cache
    # The summary warns exactly when the latest finish comes after the current's last time.
    outlasts = max(finishes) > LAST_TIME[case.field]
    assert bool(s["warnings"]) == outlasts, (s["warnings"], max(finishes))
    if outlasts:
        (warning,) = s["warnings"]
        assert "outlasts the current" in warning
        if case.field == "dataset":
            assert f"the dataset's last time step, {_instant(LAST_TIME['dataset'])}" in warning


def _check_gpx(case: Case, text: str) -> None:
    tree = assert_valid_gpx(text)
    ns = {"g": "http://www.topografix.com/GPX/1/1"}
    points = tree.findall(".//g:rte/g:rtept", ns)
    assert points
    times = [p.findtext("g:time", namespaces=ns) for p in points]
    if case.start_time:
        assert all(times), "every route point carries <time> when the mission has a start"
        seconds = [_seconds(t) for t in times]
        assert min(seconds) >= 0.0  # type: ignore[type-var]
    else:
        assert not any(times)


@pytest.mark.parametrize("case", [pytest.param(c, id=c.id) for c in CASES])
def test_time_combination(client: TestClient, case: Case, tmp_path: Path) -> None:
    body = request_of(case, _dataset(client))
    sc = body["scenario"]
    refusal = expected_refusal(case)
    answer = client.post("/v1/jobs", json=body)
    if refusal is not None and refusal[0] == "submit":
        _named_error(answer, *refusal[1:])
        return
    assert answer.status_code == 202, answer.text
    job_id = answer.json()["id"]
    status = wait_status(client, job_id, timeout=120)
    assert status["status"] == "succeeded", status
    url = f"/v1/jobs/{job_id}/result"
    fc = client.get(url).json()
    _check_result(case, sc, fc)
    if refusal is not None:
        assert case.output in ("gpx", "qgc")
        exports = {"gpx": f"{url}.gpx", "qgc": f"{url}?format=qgc&vehicle=V1"}
        _named_error(client.get(exports[case.output]), *refusal[1:])
        return
    if case.output == "summary":
        answer = client.get(url, params={"format": "summary"})
        assert answer.status_code == 200
        Summary.model_validate(answer.json())
        assert answer.json() == fc["summary"]
    elif case.output == "gpx":
        answer = client.get(f"{url}.gpx")
        assert answer.status_code == 200, answer.text
        assert answer.headers["content-type"].startswith("application/gpx+xml")
        _check_gpx(case, answer.text)
    elif case.output == "qgc":
        routed = [v for v, targets in fc["summary"]["routes"].items() if targets]
        for vehicle in routed:
            answer = client.get(url, params={"format": "qgc", "vehicle": vehicle})
            assert answer.status_code == 200, answer.text
            plan = answer.json()
            assert_valid_qgc_plan(plan)
            if case.constraint == "ends":
                lon, lat = _to_result_frame(case, sc["vehicles"][0]["end"])
                last = plan["mission"]["items"][-1]["params"]
                assert math.dist([last[5], last[4]], [lon, lat]) < 1e-6
    elif case.output == "map":
        page = client.get(f"/v1/jobs/{job_id}/map")
        assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
    elif case.output == "plot":
        png = draw(map_layers(sc, fc), tmp_path / "plot.png", size_px=(320, 240), dpi=40)
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_cases_cover_every_pair() -> None:
    seen = set().union(*(pairs_of(c) for c in CASES))
    assert every_pair(FACTORS) <= seen
    # Every pair that can run to an answer does so in some case, not only in a refusal.
    product = itertools.product(*FACTORS)
    possible = set().union(*(pairs_of(c) for c in product if runs(c)))
    answered = set().union(*(pairs_of(c) for c in CASES if runs(c)))
    assert possible <= answered, possible - answered
    assert len(CASES) < 70, "pairwise, not the full product (3 x 4 x 8 x 5 x 6 = 2880)"


def test_a_dataset_read_in_time_needs_start_time(client: TestClient) -> None:
    body = request_of(Case("origin", "dataset", "none", "greedy", "geojson"), _dataset(client))
    del body["scenario"]["start_time"]
    _named_error(client.post("/v1/jobs", json=body), 422, "invalid_input", ["scenario"])


# --- time-varying against frozen ------------------------------------------------------------


def _frozen_field(kind: str, dataset_id: str) -> dict[str, Any]:
    """The frozen field of each kind these tests compare with (its first frame)."""
    case = Case("origin", kind, "none", "exact", "geojson")
    field = _field(case, dataset_id)
    if kind == "dataset":
        return {"kind": "dataset", "id": dataset_id, "time": START}
    field.pop("times")
    for name in ("velocity", "gradient", "offset", "u", "v"):
        if name in field:
            field[name] = field[name][0]
    return field


def _repeated(field: dict[str, Any], times: list[float]) -> dict[str, Any]:
    """``field`` (frozen) with ``times``, every frame the same."""
    out = {**field, "times": times}
    for name in ("velocity", "gradient", "offset", "u", "v"):
        if name in field:
            out[name] = [field[name]] * len(times)
    return out


def cmems_steady() -> Any:
    """The CMEMS-layout dataset of `cmems_in_time` with every step equal to its first."""
    ds = cmems_in_time()
    for name in ("uo", "vo"):
        values = ds[name].values.copy()
        values[:] = values[:1]
        ds[name] = (ds[name].dims, values, ds[name].attrs)
    return ds


def _solve(client: TestClient, sc: dict[str, Any], algorithm: str = "exact") -> dict[str, Any]:
    job = client.post("/v1/jobs", json={"scenario": sc, "algorithm": algorithm})
    assert job.status_code == 202, job.text
    status = wait_status(client, job.json()["id"], timeout=60)
    assert status["status"] == "succeeded", status
    return dict(client.get(f"/v1/jobs/{job.json()['id']}/result").json())


@pytest.mark.parametrize("kind", FIELDS)
def test_equal_frames_in_time_give_the_frozen_objective(client: TestClient, kind: str) -> None:
    case = Case("origin", kind, "none", "exact", "geojson")
    frozen_sc = scenario(case, _dataset(client))
    frozen_sc["field"] = _frozen_field(kind, _dataset(client))
    timed_sc = scenario(case, _dataset(client))
    if kind == "dataset":
        answer = client.post(
            "/v1/datasets",
            content=to_bytes(cmems_steady()),
            headers={"Content-Type": "application/x-netcdf"},
        )
        assert answer.status_code == 201, answer.text
        steady = answer.json()["id"]
        frozen_sc["field"]["id"] = timed_sc["field"]["id"] = steady
    else:
        timed_sc["field"] = _repeated(frozen_sc["field"], [0.0, 900.0, 2000.0, 5000.0])
    frozen, timed = _solve(client, frozen_sc), _solve(client, timed_sc)
    assert frozen["summary"]["time_dependent"] is False
    assert timed["summary"]["time_dependent"] is True
    assert timed["summary"]["objective"] == pytest.approx(frozen["summary"]["objective"], rel=0.01)


def _without_runtime(fc: dict[str, Any]) -> dict[str, Any]:
    return {**fc, "summary": {k: v for k, v in fc["summary"].items() if k != "runtime_s"}}


@pytest.mark.parametrize("kind", ["uniform", "linear", "grid"])
@pytest.mark.parametrize("algorithm", ["exact", "dtaa"])
def test_one_time_is_the_frozen_field_bit_for_bit(kind: str, algorithm: str) -> None:
    case = Case("local", kind, "launch", algorithm, "geojson")
    frozen_sc = scenario(case, "0" * 64)
    frozen_sc["field"] = _frozen_field(kind, "0" * 64)
    once_sc = {**frozen_sc, "field": _repeated(frozen_sc["field"], [_instant(300.0)])}
    frozen = driftfleet.solve(frozen_sc, algorithm, seed=0).model_dump(mode="json")
    once = driftfleet.solve(once_sc, algorithm, seed=0).model_dump(mode="json")
    assert once["summary"]["time_dependent"] is False
    assert once["summary"].get("time_model") is None
    assert _without_runtime(once) == _without_runtime(frozen)


def test_a_dataset_read_in_time_over_one_step_is_that_step_bit_for_bit(
    client: TestClient,
) -> None:
    # A start after the data's last step (within a step of it) reads that step alone.
    case = Case("origin", "dataset", "none", "exact", "geojson")
    late = _instant(LAST_TIME["dataset"] + 100.0)
    varying = scenario(case, _dataset(client))
    varying["start_time"] = late
    single = {**varying, "field": {"kind": "dataset", "id": _dataset(client)}}
    single["field"]["time"] = _instant(LAST_TIME["dataset"])
    a, b = _solve(client, varying), _solve(client, single)
    assert a["summary"]["time_dependent"] is False
    # The dataset member says what was asked for: "varying", and the data's last step.
    asked = {"requested_time", "last_time"}
    data_a, data_b = a["summary"].pop("dataset"), b["summary"].pop("dataset")
    assert data_a["requested_time"] == "varying" and data_a["last_time"] == data_a["time"]
    assert {k: v for k, v in data_a.items() if k not in asked} == {
        k: v for k, v in data_b.items() if k not in asked
    }
    assert _without_runtime(a) == _without_runtime(b)
