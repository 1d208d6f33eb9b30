"""The vehicular channel: vehicles with lamps and PDs, road-side lights, line-of-sight blocking,
per-epoch fleet connectivity and bounds, and outdoor ambient light."""
