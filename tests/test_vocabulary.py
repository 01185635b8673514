"""One vocabulary: every error code the server can produce is a member of the SDK's
`ErrorCode`, so clients can match on the enum."""

from __future__ import annotations

import ast
from pathlib import Path

from driftfleet_client import ErrorCode

from tests.helpers.processes import ROOT

PRODUCERS = {"ServiceError": 1, "error_body": 0, "error_json": 0}
"""The error constructors, and where their code argument stands."""


def codes_in_source() -> dict[str, str]:
    """Every literal error code in the server's code: arguments of the error constructors,
    ``code = "..."`` class attributes, and ``{"code": "..."}`` dicts; code -> first file."""
    found: dict[str, str] = {}
    for folder in ("service", "workers", "driftfleet", "schemas"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                values: list[ast.expr] = []
                if isinstance(node, ast.Call):
                    name = getattr(node.func, "id", getattr(node.func, "attr", None))
                    if name in PRODUCERS:  # ServiceError(status, code, ...), error_body(code, ...)
                        at = PRODUCERS[name]
                        values = node.args[at : at + 1]
                elif isinstance(node, ast.Assign) and any(
                    getattr(t, "id", None) == "code" for t in node.targets
                ):
                    values = [node.value]
                elif isinstance(node, ast.Dict):
                    values = [
                        v
                        for k, v in zip(node.keys, node.values, strict=True)
                        if isinstance(k, ast.Constant) and k.value == "code"
                    ]
                for v in values:
                    if isinstance(v, ast.Constant) and isinstance(v.value, str):
                        found.setdefault(v.value, str(Path(path).relative_to(ROOT)))
    return found


def test_every_error_code_in_the_source_is_an_error_code_member() -> None:
    found = codes_in_source()
    assert len(found) > 15  # the scan sees the codes (a broken scan would pass vacuously)
    unknown = {code: where for code, where in found.items() if code not in set(ErrorCode)}
    assert unknown == {}


def test_codes_by_status_and_domain_errors_are_members() -> None:
    from driftfleet.service.errors import CODE_BY_STATUS
    from driftfleet.workers import errors
    from driftfleet.workers.geo.currents import DatasetError

    assert set(CODE_BY_STATUS.values()) <= set(ErrorCode)
    domain = [
        cls
        for cls in vars(errors).values()
        if isinstance(cls, type) and issubclass(cls, errors.MissionError)
    ]
    assert len(domain) >= 6
    for cls in [*domain, DatasetError]:
        assert cls.code in set(ErrorCode), cls
