"""docs/operating.md's environment-variable table is the settings objects' own (cannot drift)."""

from __future__ import annotations

import subprocess
import sys

import pytest
from driftfleet.service.settings import Settings
from driftfleet.workers.runtime.settings import WorkerSettings
from pydantic import Field

from driftfleet import settings_doc
from tests.helpers.processes import ROOT

OPERATING = ROOT / "docs" / "operating.md"


def test_operating_md_holds_the_generated_table() -> None:
    text = OPERATING.read_text()
    # Regenerating changes nothing: run `python -m driftfleet.settings_doc --write
    # docs/operating.md` after changing a setting.
    assert settings_doc.embed(text, settings_doc.render_table()) == text


def test_every_setting_is_in_the_table_once_with_its_default() -> None:
    table = settings_doc.render_table()
    assert len(table.splitlines()) == 2 + len(Settings.model_fields)
    for name in WorkerSettings.model_fields:
        assert name in Settings.model_fields
    assert "| `REDIS_URL` (or `DRIFTFLEET_REDIS_URL`) | unset | API, workers |" in table
    assert "| `DRIFTFLEET_JOB_TIMEOUT_S` | `600` | API, workers |" in table
    assert "| `DRIFTFLEET_MAX_BODY_BYTES` | `4194304` | API |" in table
    assert "(> 0, <= 32)" in table  # DRIFTFLEET_EMBEDDED_WORKERS' bounds


def test_a_setting_without_a_description_is_refused() -> None:
    class Undocumented(Settings):
        mystery_s: int = Field(3, gt=0)

    with pytest.raises(ValueError, match="mystery_s"):
        settings_doc.rows(Undocumented)


def test_embed_needs_the_markers() -> None:
    with pytest.raises(ValueError, match="markers"):
        settings_doc.embed("no markers here\n", "| table |\n")
    doc = f"before\n{settings_doc.BEGIN}\nold\n{settings_doc.END}\nafter\n"
    assert settings_doc.embed(doc, "new\n") == (
        f"before\n{settings_doc.BEGIN}\nnew\n{settings_doc.END}\nafter\n"
    )


def test_the_module_prints_the_table() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "driftfleet.settings_doc"],
        capture_output=True,
        text=True,
        check=True,
        cwd=ROOT,
    ).stdout
    assert out == settings_doc.render_table()
