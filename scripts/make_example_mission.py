#!/usr/bin/env python3
"""Writes missions/monterey-survey.geojson and missions/monterey-bathy.asc: a survey off
Monterey (36.80 N, 121.95 W) as a GIS would hand it over.

    python3 scripts/make_example_mission.py

12 waypoints, 6 survey lines (tasks), charted obstacles of all three kinds, a keep-out
zone (a protected area) across the middle of the field, and a bathymetry grid (degrees,
elevation negative below the surface) with a seamount under survey line 7-8. Positions are
laid out in metres east/north of the start and written in degrees with a local scale
(the file is data: the stack converts it exactly on WGS84).
"""
import json
import math
import os

LAT0, LON0 = 36.80, -121.95
M_PER_DEG_LAT = 110_980.0
M_PER_DEG_LON = 111_320.0 * math.cos(math.radians(LAT0))


def lonlat(e, n):
    return [round(LON0 + e / M_PER_DEG_LON, 8), round(LAT0 + n / M_PER_DEG_LAT, 8)]


def floor_depth(e, n):
    """Seafloor depth (m): a slope deepening to the west and south, a seamount on line 7-8."""
    base = 100.0 + 0.012 * e - 0.004 * n
    seamount = 92.0 * math.exp(-((e - 4250.0) ** 2 + (n - 3850.0) ** 2) / (2 * 420.0**2))
    return base - seamount


WAYPOINTS = [  # id, east, north, depth
    (1, 0, 0, 20), (2, 1500, 800, 40), (3, 3000, 300, 60), (4, 4500, 1200, 60),
    (5, 6000, 500, 50), (6, 6500, 2500, 50), (7, 5000, 3500, 60), (8, 3500, 4200, 60),
    (9, 2000, 3800, 40), (10, 500, 3300, 30), (11, 3600, 2300, 55), (12, 200, 1500, 15),
]
TASKS = [(3, 4, 8), (4, 5, 5), (6, 7, 4), (7, 8, 9), (9, 10, 6), (11, 6, 3)]
OBSTACLES = [  # kind, east, north, depth, radius, extra
    ("static", 3750, 780, 60, 50, {}),          # a wreck on line 3-4
    ("static", 5300, 820, 50, 30, {}),          # a mooring near line 4-5
    ("uncertain", 6270, 1500, 50, 40, {"radius_sigma_m": 5.0}),
    ("uncertain", 2750, 4000, 50, 35, {"radius_sigma_m": 4.0}),
    ("moving", 1200, 3650, 35, 20, {"velocity_mps": [0.05, -0.02]}),
    ("moving", 5600, 3050, 55, 25, {"velocity_mps": [-0.04, 0.03, 0.0]}),
]
KEEP_OUT = [(1000, 1800), (2600, 1800), (2600, 2900), (1000, 2900)]


def main():
    here = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "missions")
    features = []
    for wid, e, n, d in WAYPOINTS:
        props = {"role": "waypoint", "id": wid, "depth_m": d, "name": f"WP{wid}"}
        if wid == 1:
            props["start"] = True
        if wid == 12:
            props["destination"] = True
        features.append({"type": "Feature", "geometry": {"type": "Point", "coordinates": lonlat(e, n)}, "properties": props})
    pos = {w[0]: (w[1], w[2]) for w in WAYPOINTS}
    for a, b, w in TASKS:
        features.append({
            "type": "Feature",
            "geometry": {"type": "LineString", "coordinates": [lonlat(*pos[a]), lonlat(*pos[b])]},
            "properties": {"role": "task", "from": a, "to": b, "weight": w, "line": f"L{a}-{b}"},
        })
    for kind, e, n, d, r, extra in OBSTACLES:
        props = {"role": "obstacle", "kind": kind, "depth_m": d, "radius_m": r, **extra}
        features.append({"type": "Feature", "geometry": {"type": "Point", "coordinates": lonlat(e, n)}, "properties": props})
    ring = [lonlat(e, n) for e, n in KEEP_OUT] + [lonlat(*KEEP_OUT[0])]
    features.append({
        "type": "Feature",
        "geometry": {"type": "Polygon", "coordinates": [ring]},
        "properties": {"role": "keep_out", "name": "protected area"},
    })
    doc = {
        "type": "FeatureCollection",
        "mission": {
            "name": "monterey-survey",
            "budget": {"t_available_s": 7200},
            "seafloor": {"grid": "monterey-bathy.asc", "min_altitude_m": 5},
        },
        "features": features,
    }
    with open(os.path.join(here, "monterey-survey.geojson"), "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")
    # The grid: cells of 0.0008 degrees over the field and a margin.
    cell = 0.0008
    lon_min, lat_min = LON0 - 1000 / M_PER_DEG_LON, LAT0 - 1500 / M_PER_DEG_LAT
    ncols = math.ceil((9000 / M_PER_DEG_LON) / cell)
    nrows = math.ceil((7000 / M_PER_DEG_LAT) / cell)
    lines = [f"ncols {ncols}", f"nrows {nrows}", f"xllcorner {lon_min:.8f}", f"yllcorner {lat_min:.8f}",
             f"cellsize {cell}", "NODATA_value -9999"]
    for r in range(nrows - 1, -1, -1):
        lat = lat_min + (r + 0.5) * cell
        row = []
        for c in range(ncols):
            lon = lon_min + (c + 0.5) * cell
            e, n = (lon - LON0) * M_PER_DEG_LON, (lat - LAT0) * M_PER_DEG_LAT
            row.append(f"{-floor_depth(e, n):.2f}")
        lines.append(" ".join(row))
    with open(os.path.join(here, "monterey-bathy.asc"), "w") as f:
        f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
