"""What a result becomes for its readers: RFC 7946 GeoJSON, GPX and QGroundControl exports,
and the map page's layers."""
