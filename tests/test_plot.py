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


def near(path: Path, colour: str, tolerance: int = 3) -> int:
    """Pixels of ``path`` within ``tolerance`` of ``colour`` (#rrggbb) in every channel."""
    pixels = (image.imread(path)[:, :, :3] * 255).round().astype(np.int16).reshape(-1, 3)
    rgb = np.array([int(colour[i : i + 2], 16) for i in (1, 3, 5)])
    return int((np.abs(pixels - rgb).max(axis=1) <= tolerance).sum())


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
