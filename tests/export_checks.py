"""Validators of exported files as their tools read them: GPX 1.1 against the published XSD
(tests/data/gpx11.xsd), QGroundControl plans against the keys, types and versions
QGroundControl's loaders require (PlanMasterController, MissionController
``_loadJsonMissionFileV2``, MissionItem ``load``)."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Any

XSD = Path(__file__).parent / "data" / "gpx11.xsd"
MAV_CMD_NAV_WAYPOINT = 16


@lru_cache(maxsize=1)
def _gpx_schema() -> Any:
    from lxml import etree

    return etree.XMLSchema(etree.parse(str(XSD)))


def assert_valid_gpx(text: str) -> Any:
    """Validate a GPX document against the GPX 1.1 schema; returns its parsed tree."""
    from lxml import etree

    tree = etree.fromstring(text.encode())
    schema = _gpx_schema()
    assert schema.validate(tree), schema.error_log
    return tree


def _number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


# (key, JSON type, required) as QGroundControl's JsonHelper::validateKeys checks them.
PLAN_KEYS = (
    ("fileType", str, True),
    ("version", int, True),
    ("groundStation", str, True),
    ("mission", dict, True),
    ("geoFence", dict, True),
    ("rallyPoints", dict, True),
)
MISSION_KEYS = (
    ("version", int, True),
    ("plannedHomePosition", list, True),
    ("items", list, True),
    ("firmwareType", int, True),
    ("vehicleType", int, False),
    ("cruiseSpeed", float, False),
    ("hoverSpeed", float, False),
    ("globalPlanAltitudeMode", int, False),
)
ITEM_KEYS = (
    ("type", str, True),
    ("frame", int, True),
    ("command", int, True),
    ("params", list, True),
    ("autoContinue", bool, True),
    ("doJumpId", int, False),
)


def _check_keys(obj: dict[str, Any], keys: tuple[tuple[str, type, bool], ...], where: str) -> None:
    for key, kind, required in keys:
        if key not in obj:
            assert not required, f"{where}: required key {key!r} missing"
            continue
        value = obj[key]
        if kind in (int, float):
            assert _number(value), f"{where}.{key} must be a JSON number, got {value!r}"
        else:
            assert isinstance(value, kind), f"{where}.{key} must be {kind.__name__}"


def assert_valid_qgc_plan(plan: dict[str, Any]) -> None:
    """What QGroundControl requires of a ``.plan`` file it opens (plan version 1, mission
    version 2 of SimpleItems, geofence and rally points version 2)."""
    _check_keys(plan, PLAN_KEYS, "plan")
    assert plan["fileType"] == "Plan" and plan["version"] == 1
    mission = plan["mission"]
    _check_keys(mission, MISSION_KEYS, "mission")
    assert mission["version"] == 2
    home = mission["plannedHomePosition"]
    # loadGeoCoordinate with the altitude required: [lat, lon, alt].
    assert len(home) == 3 and all(_number(x) for x in home)
    assert -90 <= home[0] <= 90 and -180 <= home[1] <= 180
    assert mission["items"], "a plan must contain at least one mission item"
    for k, item in enumerate(mission["items"]):
        _check_keys(item, ITEM_KEYS, f"mission.items[{k}]")
        assert item["type"] == "SimpleItem"
        params = item["params"]
        assert len(params) == 7, "params must contain 7 values"
        assert all(p is None or _number(p) for p in params), "params: numbers or null"
        if item["command"] == MAV_CMD_NAV_WAYPOINT:
            lat, lon = params[4], params[5]
            assert -90 <= lat <= 90 and -180 <= lon <= 180
            assert params[0] is not None and params[0] >= 0, "hold time is seconds >= 0"
    for section in ("geoFence", "rallyPoints"):
        assert plan[section]["version"] == 2
    assert isinstance(plan["geoFence"].get("circles", []), list)
    assert isinstance(plan["geoFence"].get("polygons", []), list)
    assert isinstance(plan["rallyPoints"].get("points", []), list)
