"""The environment-variable table of docs/operating.md, generated from the settings objects.

The pydantic-settings classes (`driftfleet.workers.runtime.settings.WorkerSettings`, read by
the API and the workers, and `driftfleet.service.settings.Settings`, the API's, which extends
it) are the one definition of every variable, its default, its bounds and its meaning; this
module renders them as a Markdown table, and a test regenerates it and compares it with the
copy in docs/operating.md, so the documentation cannot drift from the code.

Usage::

    python -m driftfleet.settings_doc                            # print the table
    python -m driftfleet.settings_doc --write docs/operating.md  # refresh it between the markers
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from pydantic import AliasChoices
from pydantic.fields import FieldInfo
from pydantic_settings import BaseSettings

from driftfleet.service.settings import Settings
from driftfleet.workers.runtime.settings import WorkerSettings

BEGIN = (
    "<!-- settings-table:begin (python -m driftfleet.settings_doc --write docs/operating.md) -->"
)
END = "<!-- settings-table:end -->"

__all__ = ["BEGIN", "END", "embed", "main", "render_table", "rows"]


def env_names(name: str, field: FieldInfo, prefix: str) -> list[str]:
    """The environment variables a field is read from, the preferred one first.

    Parameters
    ----------
    name : str
        The field's attribute name.
    field : FieldInfo
        Its pydantic field.
    prefix : str
        The settings class's ``env_prefix``.

    Returns
    -------
    list of str
        ``PREFIX_NAME`` upper-cased, or the field's alias choices (``REDIS_URL`` ...).
    """
    alias = field.validation_alias
    if isinstance(alias, AliasChoices):
        return [str(choice) for choice in alias.choices]
    if isinstance(alias, str):
        return [alias]
    return [f"{prefix}{name}".upper()]


def default_text(field: FieldInfo) -> str:
    """The default as one would type it into the environment (``unset`` for None, ``""``)."""
    value = field.default
    if value is None:
        return "unset"
    if value == "":
        return "empty"
    return f"`{value}`"


def bounds_text(field: FieldInfo) -> str:
    """The field's numeric bounds (``> 0``, ``>= 0, <= 1024``), empty when it has none."""
    parts = []
    # pydantic keeps Field(gt=..., le=...) as annotated-types objects, one per bound.
    for item in field.metadata:
        for attr, symbol in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<=")):
            bound = getattr(item, attr, None)
            if bound is not None:
                parts.append(f"{symbol} {bound}")
    return ", ".join(parts)


def rows(
    api: type[BaseSettings] = Settings, workers: type[BaseSettings] = WorkerSettings
) -> list[tuple[str, str, str, str]]:
    """One row per setting: variable(s), default, who reads it, description with bounds.

    Parameters
    ----------
    api : type
        The API's settings class (a subclass of ``workers``).
    workers : type
        The settings class the workers read.

    Returns
    -------
    list of tuple of str
        ``(variables, default, read by, description)`` in the classes' field order, the
        workers' fields first.

    Raises
    ------
    ValueError
        A field without a ``description``: every setting must say what it does.
    """
    prefix = str(api.model_config.get("env_prefix", ""))
    out = []
    for name, field in api.model_fields.items():
        if not field.description:
            raise ValueError(f"setting {name!r} has no description")
        names = env_names(name, field, prefix)
        variables = "`" + names[0] + "`"
        if len(names) > 1:
            variables += " (or " + ", ".join(f"`{n}`" for n in names[1:]) + ")"
        reader = "API, workers" if name in workers.model_fields else "API"
        description = field.description.replace("|", "\\|")
        bounds = bounds_text(field)
        if bounds:
            description += f" ({bounds})"
        out.append((variables, default_text(field), reader, description))
    return out


def render_table() -> str:
    """The Markdown table of every setting, ending in a newline."""
    lines = ["| variable | default | read by | what it sets |", "|---|---|---|---|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows()]
    return "\n".join(lines) + "\n"


def embed(document: str, table: str) -> str:
    """``document`` with the text between the `BEGIN` and `END` markers replaced by ``table``.

    Raises
    ------
    ValueError
        The markers are missing or out of order.
    """
    start = document.find(BEGIN)
    stop = document.find(END)
    if start < 0 or stop < start:
        raise ValueError(f"the document needs the markers {BEGIN!r} and {END!r}, in order")
    head = document[: start + len(BEGIN)]
    return head + "\n" + table + document[stop:]


def main(argv: Sequence[str] | None = None) -> int:
    """Print the table, or write it into a document between the markers."""
    parser = argparse.ArgumentParser(prog="python -m driftfleet.settings_doc")
    parser.add_argument("--write", type=Path, help="a Markdown file holding the markers")
    args = parser.parse_args(argv)
    table = render_table()
    if args.write is None:
        sys.stdout.write(table)
        return 0
    args.write.write_text(embed(args.write.read_text(), table))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
