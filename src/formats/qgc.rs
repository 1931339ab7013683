//! QGroundControl plans out (`.plan`, JSON): `fileType` "Plan", `version` 1, a mission of one
//! `SimpleItem` per waypoint of the route flown with `command` 16 (MAV_CMD_NAV_WAYPOINT),
//! `params[4]`/`params[5]` latitude/longitude and `params[6]` = −depth (as ArduSub takes
//! it), `plannedHomePosition` at the start; keep-out zones as exclusion geofence polygons.

use serde_json::{Value, json};

use super::run_geo::RunGeo;

/// MAV_CMD_NAV_WAYPOINT.
const NAV_WAYPOINT: u32 = 16;
/// MAV_FRAME_GLOBAL_RELATIVE_ALT (altitude relative to home, the surface).
const FRAME_RELATIVE_ALT: u32 = 3;
/// MAV_AUTOPILOT_ARDUPILOTMEGA and MAV_TYPE_SUBMARINE (ArduSub).
const FIRMWARE_ARDUPILOT: u32 = 3;
const VEHICLE_SUBMARINE: u32 = 12;

pub fn plan(run: &RunGeo, cruise_speed_mps: f64) -> Value {
    let items: Vec<Value> = run
        .flown
        .iter()
        .filter_map(|id| run.waypoint(*id))
        .enumerate()
        .map(|(k, w)| {
            json!({
                "type": "SimpleItem",
                "autoContinue": true,
                "command": NAV_WAYPOINT,
                "doJumpId": k + 1,
                "frame": FRAME_RELATIVE_ALT,
                "params": [0, 0, 0, null, w.at.lat_deg, w.at.lon_deg, -w.depth_m],
            })
        })
        .collect();
    let home = run.waypoint(run.start).map_or(json!([0.0, 0.0, 0.0]), |w| {
        json!([w.at.lat_deg, w.at.lon_deg, 0.0])
    });
    let fences: Vec<Value> = run
        .keep_out
        .iter()
        .map(|(_, ring)| {
            // QGC's polygons are open rings of [lat, lon].
            let open = &ring[..ring.len().saturating_sub(1)];
            json!({
                "inclusion": false,
                "version": 1,
                "polygon": open.iter().map(|p| json!([p.lat_deg, p.lon_deg])).collect::<Vec<_>>(),
            })
        })
        .collect();
    json!({
        "fileType": "Plan",
        "version": 1,
        "groundStation": "auv-stack",
        "mission": {
            "version": 2,
            "firmwareType": FIRMWARE_ARDUPILOT,
            "vehicleType": VEHICLE_SUBMARINE,
            "cruiseSpeed": cruise_speed_mps,
            "hoverSpeed": 0,
            "items": items,
            "plannedHomePosition": home,
        },
        "geoFence": {"version": 2, "circles": [], "polygons": fences},
        "rallyPoints": {"version": 2, "points": []},
    })
}
