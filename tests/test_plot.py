"""`driftfleet plot`: a PNG of the stated size, for a local and a geographic job."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from matplotlib import image

from driftfleet.cli import main
from tests.map_cases import geographic_case, local_case

MIN_COLOURS = 200
"""Distinct colours a real map has (field scale, routes, labels, anti-aliasing); a blank or
axes-only picture has a few dozen."""


def colours(path: Path) -> int:
    pixels = (image.imread(path)[:, :, :3] * 255).astype(np.uint8).reshape(-1, 3)
    return len(np.unique(pixels, axis=0))


def plot_result(
    tmp_path: Path, scenario: dict[str, Any], result: dict[str, Any], *args: str
) -> Path:
    """Run `driftfleet plot --result` on files of ``scenario`` and ``result``."""
    (tmp_path / "s.json").write_text(json.dumps(scenario))
    (tmp_path / "r.geojson").write_text(json.dumps(result))
    out = tmp_path / "map.png"
    assert (
        main(
            [
                "plot",
                str(tmp_path / "s.json"),
                "--result",
                str(tmp_path / "r.geojson"),
                "--out",
                str(out),
                *args,
            ]
        )
        == 0
    )
    return out


def test_plot_solves_and_writes_the_default_size(tmp_path: Path) -> None:
    scenario, _ = local_case()
    src = tmp_path / "scenario.json"
    src.write_text(json.dumps(scenario))
    out = tmp_path / "map.png"
    assert main(["plot", str(src), "--algorithm", "greedy", "--out", str(out), "-q"]) == 0
    picture = image.imread(out)
    assert picture.shape[:2] == (1200, 1600)  # rows x columns: 1600 x 1200 px
    assert colours(out) > MIN_COLOURS


def test_plot_draws_a_given_result_at_a_chosen_size(tmp_path: Path) -> None:
    out = plot_result(tmp_path, *local_case(), "--width", "800", "--height", "600", "--dpi", "100")
    assert image.imread(out).shape[:2] == (600, 800)


def test_plot_draws_a_geographic_result(tmp_path: Path) -> None:
    out = plot_result(tmp_path, *geographic_case())
    assert image.imread(out).shape[:2] == (1200, 1600)
    assert colours(out) > MIN_COLOURS


def test_plot_of_an_invalid_scenario_exits_2_naming_the_field(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scenario, _ = local_case()
    scenario["vehicles"][0]["speed"] = 0
    (tmp_path / "s.json").write_text(json.dumps(scenario))
    out = tmp_path / "none.png"
    assert main(["plot", str(tmp_path / "s.json"), "--out", str(out), "-q"]) == 2
    assert "scenario.vehicles.0.speed" in capsys.readouterr().err
    assert not out.exists()


def is_near(path: Path, colour: str, tolerance: int = 3) -> np.ndarray:
    """Whether each pixel of ``path`` is within ``tolerance`` of ``colour`` (#rrggbb) in every
    channel."""
    pixels = (image.imread(path)[:, :, :3] * 255).round().astype(np.int16).reshape(-1, 3)
    rgb = np.array([int(colour[i : i + 2], 16) for i in (1, 3, 5)])
    return np.asarray(np.abs(pixels - rgb).max(axis=1) <= tolerance)


def near(path: Path, colour: str, tolerance: int = 3) -> int:
    """Pixels of ``path`` within ``tolerance`` of ``colour`` (#rrggbb) in every channel."""
    return int(is_near(path, colour, tolerance).sum())


def test_plot_draws_a_dataset_missions_currents_and_land(tmp_path: Path) -> None:
    from driftfleet.workers.outputs.map_layers import LAND_COLOUR

    from tests.map_cases import GULF_CURRENTS, dataset_case

    scenario, result, _ = dataset_case()
    out = plot_result(tmp_path, scenario, result, "--currents", str(GULF_CURRENTS))
    # The coast and the island: ~90,000 of the 1600 x 1200 px (none without --currents).
    assert near(out, LAND_COLOUR) > 30_000
    # The coastal jet's arrows, in the palest colours of the speed scale (0.6-0.7 m/s).
    assert near(out, "#addc30", 40) > 200
    # A dataset this process does not hold (not passed with --currents): no land to draw.
    scenario["field"]["id"] = "e" * 64
    bare = plot_result(tmp_path, scenario, result)
    assert near(bare, LAND_COLOUR) < 1_000


def test_plot_marks_skipped_targets(tmp_path: Path) -> None:
    scenario, result = local_case()
    (tmp_path / "plain").mkdir()
    plain = plot_result(tmp_path / "plain", scenario, result)
    result["summary"]["skipped"] = ["T2", "T3"]
    (tmp_path / "skipped").mkdir()
    marked = plot_result(tmp_path / "skipped", scenario, result)
    # Hollow grey rings, grey italic labels and a legend entry: more of the skipped grey.
    assert near(marked, "#777777", 20) > near(plain, "#777777", 20) + 20


START = "2026-06-01T06:00:00Z"


def tide_files(tmp_path: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """The tide mission (currents that change in time) with a start_time."""
    from tests.map_cases import tide_case

    scenario, result = tide_case()
    scenario["start_time"] = START
    result["summary"]["start_time"] = START
    return scenario, result


def test_plot_at_a_time_draws_the_current_then_and_every_vehicle(tmp_path: Path) -> None:
    scenario, result = tide_files(tmp_path)
    (tmp_path / "start").mkdir()
    start = plot_result(tmp_path / "start", scenario, result)
    (tmp_path / "at").mkdir()
    later = plot_result(tmp_path / "at", scenario, result, "--at", "450")
    assert image.imread(later).shape[:2] == (1200, 1600)
    assert colours(later) > MIN_COLOURS
    # A dot per vehicle in its colour: red pixels (V2's) where the plain picture has none.
    assert (is_near(later, "#d62728", 10) & ~is_near(start, "#d62728", 10)).sum() > 120
    # The same time as an RFC 3339 instant draws the same picture.
    (tmp_path / "instant").mkdir()
    instant = plot_result(tmp_path / "instant", scenario, result, "--at", "2026-06-01T06:07:30Z")
    assert np.array_equal(image.imread(instant), image.imread(later))
    # Slack water at 300 s: no arrow at all, so fewer colours than with the tide running.
    (tmp_path / "slack").mkdir()
    slack = plot_result(tmp_path / "slack", scenario, result, "--at", "300")
    assert not np.array_equal(image.imread(slack), image.imread(later))


def test_plot_at_a_time_of_a_frozen_current_places_the_vehicles(tmp_path: Path) -> None:
    scenario, result = local_case()
    (tmp_path / "plain").mkdir()
    plain = plot_result(tmp_path / "plain", scenario, result)
    (tmp_path / "at").mkdir()
    later = plot_result(tmp_path / "at", scenario, result, "--at", "200")
    assert (is_near(later, "#d62728", 10) & ~is_near(plain, "#d62728", 10)).sum() > 120


def test_titles_say_when_the_picture_is() -> None:
    from driftfleet.workers.outputs.map_layers import map_layers

    from driftfleet.plot import _title
    from tests.map_cases import tide_case

    scenario, result = tide_case()
    result["summary"]["start_time"] = START
    assert _title(map_layers(scenario, result)) == (
        "docs example\ncurrents at the mission start, t = 0:00:00 (2026-06-01T06:00:00Z)"
    )
    assert _title(map_layers(scenario, result, at=450)) == (
        "docs example\ncurrents and vehicles at t = 0:07:30 (2026-06-01T06:07:30Z)"
    )
    frozen, plain = local_case()
    assert _title(map_layers(frozen, plain)) == "docs example"
    assert _title(map_layers(frozen, plain, at=61)) == "docs example\nvehicles at t = 0:01:01"


@pytest.mark.parametrize(
    ("at", "code"),
    [
        ("soon", "invalid_time"),
        ("nan", "invalid_time"),
        ("inf", "invalid_time"),
        ("2026-06-01T06:00:00", "invalid_time"),  # an instant needs its offset
        ("-1", "before_start"),
        ("2026-06-01T05:59:59Z", "before_start"),
        ("2e9", "time_range"),
    ],
)
def test_a_bad_at_is_a_named_error_before_any_solve(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], at: str, code: str
) -> None:
    scenario, _ = tide_files(tmp_path)
    (tmp_path / "s.json").write_text(json.dumps(scenario))
    out = tmp_path / "none.png"
    assert main(["plot", str(tmp_path / "s.json"), "--at", at, "--out", str(out), "-q"]) == 2
    assert f"error ({code}) at --at: " in capsys.readouterr().err
    assert not out.exists()


def test_an_instant_without_a_start_time_is_a_named_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scenario, _ = local_case()
    (tmp_path / "s.json").write_text(json.dumps(scenario))
    args = ["plot", str(tmp_path / "s.json"), "--at", "2026-06-01T06:00:00Z", "--out", "x.png"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "error (needs_start_time) at --at: " in err and "start_time" in err


def test_at_seconds_reads_seconds_and_instants() -> None:
    from driftfleet.plot import at_seconds

    assert at_seconds("0", None) == 0.0
    assert at_seconds("1800.5", START) == 1800.5
    assert at_seconds("2026-06-01T07:00:00Z", START) == 3600.0
    assert at_seconds("2026-06-01T09:00:00+02:00", START) == 3600.0
