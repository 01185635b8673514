"""Every feature with every other (issue 23, item 1): frame x field x constraint x algorithm x
output through the HTTP API on the embedded executor, each case a tiny scenario (three
targets, two vehicles, a few hundred cells).

The full product (3 x 5 x 4 x 5 x 4 = 1200 jobs) is too slow for CI, so the cases form a
*pairwise* covering array: every pair of values of any two factors appears in at least one
case (about thirty), built greedily and deterministically from the product. Each case gives a
valid answer (checked against its format: RFC 7946 GeoJSON, the summary model, the GPX 1.1
XSD, QGroundControl's plan rules, and what the constraint promises) or a named 4xx that the
combination is expected to give; never a 5xx or a traceback.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator
from functools import lru_cache
from pathlib import Path
from typing import Any, NamedTuple

import pytest
from driftfleet.schemas.frames import Frame
from driftfleet.schemas.result import FeatureCollection, Summary
from driftfleet.service.app import create_app
from driftfleet.service.settings import Settings
from driftfleet.workers.outputs.map_layers import map_layers
from fastapi.testclient import TestClient

from driftfleet.plot import draw
from tests.export_checks import assert_valid_gpx, assert_valid_qgc_plan
from tests.helpers.covering import pairwise
from tests.helpers.processes import ROOT, wait_status

FRAMES = ("local", "origin", "EPSG:4326")
FIELDS = ("uniform", "linear", "grid", "dataset", "matrix")
CONSTRAINTS = ("none", "ends", "service", "endurance")
ALGORITHMS = ("dtaa", "ga", "greedy", "hgs", "exact")
OUTPUTS = ("geojson", "summary", "gpx", "qgc")
FACTORS = (FRAMES, FIELDS, CONSTRAINTS, ALGORITHMS, OUTPUTS)

ORIGIN = (4.05, 43.15)
"""Open water of examples/gulf_currents.nc."""
LOCAL_SIZE = 2000.0
GEO_BOX = (4.05, 43.15, 4.08, 43.17)
CURRENTS = ROOT / "examples" / "gulf_currents.nc"
SERVICE_S = 60.0
ENDURANCE_S = 20_000.0
TARGETS = (("T1", (0.2, 0.7), ["A"]), ("T2", (0.7, 0.3), ["A", "B"]), ("T3", (0.55, 0.55), ["B"]))
VEHICLES = (("V1", (0.1, 0.1), "A", 1.0), ("V2", (0.3, 0.4), "B", 1.5))
END = (0.5, 0.9)
OBSTACLE = ((0.4, 0.45), (0.62, 0.8))
OPTIONS = {"ga": {"generations": 5, "population": 12}, "hgs": {"time_limit": 0.2}}


class Case(NamedTuple):
    frame: str
    field: str
    constraint: str
    algorithm: str
    output: str

    @property
    def id(self) -> str:
        return "-".join(self)


CASES = [
    *(Case(*c) for c in pairwise(FACTORS)),
    # Recovery points in every frame, beyond what the pairs ask.
    Case("EPSG:4326", "uniform", "ends", "greedy", "qgc"),
    Case("origin", "uniform", "ends", "dtaa", "gpx"),
    Case("local", "uniform", "ends", "hgs", "geojson"),
]


def _place(case: Case, fx: float, fy: float) -> list[float]:
    """A point given as fractions of the region, in the case's frame."""
    if case.frame == "EPSG:4326":
        x0, y0, x1, y1 = GEO_BOX
        return [round(x0 + fx * (x1 - x0), 6), round(y0 + fy * (y1 - y0), 6)]
    return [fx * LOCAL_SIZE, fy * LOCAL_SIZE]


def _metres(a: tuple[float, float], b: tuple[float, float]) -> float:
    return math.dist(a, b) * LOCAL_SIZE


def scenario(case: Case, dataset_id: str) -> dict[str, Any]:
    sc: dict[str, Any] = {"name": case.id, "grid": {"cell_size": 100}}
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
    if case.constraint == "ends":
        for v in sc["vehicles"]:
            v["end"] = _place(case, *END)
    elif case.constraint == "service":
        sc["targets"][1]["service_time"] = SERVICE_S
    elif case.constraint == "endurance":
        for v in sc["vehicles"]:
            v["endurance"] = ENDURANCE_S
    if case.field == "matrix":
        # One speed: a given matrix with vehicles of two speeds fails in the pipeline today
        # (test_a_given_matrix_with_two_speeds below).
        for v in sc["vehicles"]:
            v["speed"] = 1.0
        nodes = [(t, p) for t, p, _ in TARGETS] + [(v, p) for v, p, _, _ in VEHICLES]
        if case.constraint == "ends":
            nodes += [(f"{v}:end", END) for v, *_ in VEHICLES]
        sc["cost_matrix"] = {
            "nodes": [n for n, _ in nodes],
            "times": [[_metres(p, q) for _, q in nodes] for _, p in nodes],
        }
        return sc
    (ox0, ox1), (oy0, oy1) = OBSTACLE
    a, b = _place(case, ox0, oy0), _place(case, ox1, oy1)
    sc["obstacles"] = [{"kind": "rectangle", "x": [a[0], b[0]], "y": [a[1], b[1]]}]
    if case.field == "uniform":
        sc["field"] = {"kind": "uniform", "velocity": [0.2, -0.1]}
    elif case.field == "linear":
        sc["field"] = {
            "kind": "linear",
            "gradient": [[1e-4, 0.0], [0.0, -1e-4]],
            "offset": [0.1, 0],
        }
    elif case.field == "grid":
        n = 5
        sc["field"] = {
            "kind": "grid",
            "origin": [0, 0],
            "spacing": LOCAL_SIZE / (n - 1),
            "u": [[0.05 * j for _ in range(n)] for j in range(n)],
            "v": [[-0.05 * i for i in range(n)] for _ in range(n)],
        }
    else:
        sc["field"] = {"kind": "dataset", "id": dataset_id}
    return sc


def expected_refusal(case: Case) -> tuple[str, int, str] | None:
    """(stage, status, code) of the refusal the combination must give, or None."""
    if case.algorithm == "ga" and case.constraint != "none":
        return ("submit", 422, "invalid_input")  # ga honours no mission constraint
    if case.frame == "EPSG:4326" and case.field in ("linear", "grid"):
        return ("submit", 422, "invalid_input")  # fields in local metres
    if case.frame == "local" and case.field == "dataset":
        return ("submit", 422, "invalid_input")  # a dataset needs a place on the Earth
    if case.frame == "local" and case.output in ("gpx", "qgc"):
        return ("result", 409, "export_unavailable")  # exports need positions on the Earth
    return None


@pytest.fixture(scope="module")
def client() -> Iterator[TestClient]:
    with TestClient(create_app(Settings(redis_url=None))) as c:
        yield c


@lru_cache(maxsize=1)
def _dataset(client: TestClient) -> str:
    answer = client.post(
        "/v1/datasets",
        content=Path(CURRENTS).read_bytes(),
        headers={"Content-Type": "application/x-netcdf"},
    )
    assert answer.status_code == 201, answer.text
    return str(answer.json()["id"])


def _named_error(answer: Any, status: int, code: str) -> None:
    assert answer.status_code == status, answer.text
    body = answer.json()
    assert body["code"] == code and body["message"], body


def _end_in_result(case: Case, sc: dict[str, Any]) -> list[float]:
    end = sc["vehicles"][0]["end"]
    if case.frame == "origin":
        return Frame(*ORIGIN).to_lonlat([end])[0].tolist()
    return end


def _check_geojson(case: Case, sc: dict[str, Any], fc: dict[str, Any]) -> None:
    FeatureCollection.model_validate(fc)
    geographic = case.frame != "local"
    assert fc["summary"]["crs"] == ("EPSG:4326" if geographic else "local")
    routes = [f for f in fc["features"] if f["properties"]["role"] == "route"]
    assert routes, "some vehicle has a route"
    obstacles = [f for f in fc["features"] if f["properties"]["role"] == "obstacle"]
    assert len([o for o in obstacles if o["properties"]["source"] == "scenario"]) == len(
        sc.get("obstacles", [])
    )
    for feature in routes:
        p = feature["properties"]
        assert len(p["heading_deg"]) == len(p["eta"])
        line = feature["geometry"]["coordinates"]
        line = line if feature["geometry"]["type"] == "LineString" else [line]
        if case.constraint == "ends":
            # A route with a recovery point finishes there.
            end = _end_in_result(case, sc)
            tolerance = 1e-6 if geographic else 1e-3
            assert math.dist(line[-1], end) < tolerance, (line[-1], end)
        if case.constraint == "service" and "T2" in p["targets"]:
            k = p["targets"].index("T2")
            assert p["departure"][k] - p["arrival"][k] == pytest.approx(SERVICE_S)
        if case.constraint == "endurance":
            assert p["travel_time"] <= ENDURANCE_S + 1e-6


@pytest.mark.parametrize("case", [pytest.param(c, id=c.id) for c in CASES])
def test_combination(client: TestClient, case: Case, tmp_path: Path) -> None:
    sc = scenario(case, _dataset(client))
    body = {"scenario": sc, "algorithm": case.algorithm, "seed": 0}
    body["options"] = OPTIONS.get(case.algorithm, {})
    refusal = expected_refusal(case)
    answer = client.post("/v1/jobs", json=body)
    if refusal is not None and refusal[0] == "submit":
        _named_error(answer, refusal[1], refusal[2])
        ga_refuses = case.algorithm == "ga" and case.constraint != "none"
        culprit = ["algorithm"] if ga_refuses else ["scenario", "field"]
        assert answer.json()["path"][: len(culprit)] == culprit
        return
    assert answer.status_code == 202, answer.text
    job_id = answer.json()["id"]
    status = wait_status(client, job_id, timeout=120)
    assert status["status"] == "succeeded", status
    url = f"/v1/jobs/{job_id}/result"
    fc = client.get(url).json()
    _check_geojson(case, sc, fc)
    # Every succeeded case also has its map page and its plot (small: the drawing is checked,
    # not the picture).
    page = client.get(f"/v1/jobs/{job_id}/map")
    assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
    png = draw(map_layers(sc, fc), tmp_path / "plot.png", size_px=(320, 240), dpi=40)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    if case.output == "geojson":
        return
    if refusal is not None:
        params = {"format": case.output, "vehicle": "V1"}
        _named_error(client.get(url, params=params), refusal[1], refusal[2])
        return
    if case.output == "summary":
        answer = client.get(url, params={"format": "summary"})
        assert answer.status_code == 200
        Summary.model_validate(answer.json())
        assert answer.json() == fc["summary"]
    elif case.output == "gpx":
        answer = client.get(url, params={"format": "gpx"})
        assert answer.status_code == 200 and answer.headers["content-type"].startswith(
            "application/gpx+xml"
        )
        assert_valid_gpx(answer.text)
    else:
        routed = [v for v, targets in fc["summary"]["routes"].items() if targets]
        for vehicle in routed:
            answer = client.get(url, params={"format": "qgc", "vehicle": vehicle})
            assert answer.status_code == 200, answer.text
            plan = answer.json()
            assert_valid_qgc_plan(plan)
            if case.constraint == "ends":
                lon, lat = _end_in_result(case, sc)
                last = plan["mission"]["items"][-1]["params"]
                assert math.dist([last[5], last[4]], [lon, lat]) < 1e-6


def test_a_given_matrix_with_two_speeds(client: TestClient) -> None:
    sc = scenario(Case("local", "matrix", "none", "greedy", "geojson"), _dataset(client))
    sc["vehicles"][1]["speed"] = 1.5
    job = client.post("/v1/jobs", json={"scenario": sc, "algorithm": "greedy"}).json()
    assert wait_status(client, job["id"], timeout=60)["status"] == "succeeded"


def test_the_cases_cover_every_pair() -> None:
    seen = {(i, c[i], j, c[j]) for c in CASES for i, j in itertools.combinations(range(5), 2)}
    for i, j in itertools.combinations(range(5), 2):
        for a in FACTORS[i]:
            for b in FACTORS[j]:
                assert (i, a, j, b) in seen
    assert len(CASES) < 40, "pairwise, not the full product"
