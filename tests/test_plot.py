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
