"""Result summary and the route GeoJSON (RFC 7946) the API returns (contract section 2).

The models live in the SDK (``driftfleet_client.models``) so that the service and the SDK share
one definition; this module is their home in the contract.
"""

from driftfleet_client.models import (
    GEO_UNITS,
    UNITS,
    Feature,
    FeatureCollection,
    FeatureProperties,
    Firmware,
    Geometry,
    IdleVehicleProperties,
    LineString,
    MultiPolygon,
    ObstacleProperties,
    Platform,
    Point,
    Polygon,
    QGCPlan,
    RouteProperties,
    Runtime,
    Summary,
    TargetProperties,
    TimeModel,
)

__all__ = [
    "GEO_UNITS",
    "UNITS",
    "Feature",
    "FeatureCollection",
    "FeatureProperties",
    "Firmware",
    "Geometry",
    "IdleVehicleProperties",
    "LineString",
    "MultiPolygon",
    "ObstacleProperties",
    "Platform",
    "Point",
    "Polygon",
    "QGCPlan",
    "RouteProperties",
    "Runtime",
    "Summary",
    "TargetProperties",
    "TimeModel",
]
