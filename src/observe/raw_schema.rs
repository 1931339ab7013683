//! JSON schemas of the stack's own messages as logged (`auv.*` channels of `mission.mcap` and
//! the live view), and the check `check-log` runs them through. Foxglove's well-known messages
//! come with the SDK's own (protobuf) schemas; only what Foxglove has no type for is ours.

use serde_json::{Value, json};

fn num() -> Value {
    json!({"type": "number"})
}
fn int() -> Value {
    json!({"type": "integer"})
}
fn boolean() -> Value {
    json!({"type": "boolean"})
}
fn string() -> Value {
    json!({"type": "string"})
}
fn obj(props: Vec<(&str, Value)>) -> Value {
    let required: Vec<&str> = props.iter().map(|(k, _)| *k).collect();
    let properties: serde_json::Map<String, Value> =
        props.into_iter().map(|(k, v)| (k.to_string(), v)).collect();
    json!({"type": "object", "properties": properties, "required": required})
}
fn arr(items: Value) -> Value {
    json!({"type": "array", "items": items})
}
fn titled(title: &str, mut s: Value) -> Value {
    s["title"] = json!(title);
    s
}

pub fn vehicle_state() -> Value {
    titled(
        "auv.VehicleState",
        obj(vec![
            ("position", arr(num())),
            ("attitude", arr(num())),
            ("velocity", arr(num())),
            ("cross_track_m", num()),
            ("route_version", int()),
            ("edge_index", int()),
            ("from", int()),
            ("to", int()),
            ("following", boolean()),
        ]),
    )
}

pub fn route() -> Value {
    titled(
        "auv.Route",
        obj(vec![
            ("version", int()),
            ("reason", int()),
            ("decision_for", int()),
            ("waypoints", arr(int())),
            ("edge_expected_s", arr(num())),
            ("weight", num()),
            ("t_route_s", num()),
            ("t_available_s", num()),
            ("cost", num()),
            ("cpu_ms", num()),
            ("feasible", boolean()),
        ]),
    )
}

pub fn local_path() -> Value {
    let sample = obj(vec![("t", num()), ("x", num()), ("y", num()), ("z", num())]);
    titled(
        "auv.LocalPath",
        obj(vec![
            ("route_version", int()),
            ("edge_index", int()),
            ("from", int()),
            ("to", int()),
            ("path_id", int()),
            ("reason", int()),
            ("feasible", boolean()),
            ("t_path_s", num()),
            ("hold_s", num()),
            ("t_expected_s", num()),
            ("violation", num()),
            ("cost", num()),
            ("cpu_ms", num()),
            ("samples", arr(sample)),
        ]),
    )
}

pub fn progress() -> Value {
    titled(
        "auv.MissionProgress",
        obj(vec![
            ("status", int()),
            ("current_waypoint", int()),
            ("edges_done", int()),
            ("t_available_s", num()),
            ("elapsed_s", num()),
            ("collected_weight", num()),
            ("collisions", int()),
            ("visited", arr(int())),
        ]),
    )
}

pub fn fault() -> Value {
    titled(
        "auv.Fault",
        obj(vec![
            ("role", string()),
            ("kind", string()),
            ("trigger", string()),
            ("sim_time_s", num()),
        ]),
    )
}

/// One vehicle of the fleet as the shore knows it (`/fleet/state`).
pub fn fleet_vehicle() -> Value {
    let edge = arr(int());
    titled(
        "auv.FleetVehicle",
        obj(vec![
            ("vehicle", string()),
            ("member", string()),
            ("status", string()),
            ("position", arr(num())),
            ("waypoint", int()),
            ("heading_to", int()),
            ("edges_done", int()),
            ("t_available_s", num()),
            ("collected_weight", num()),
            ("task_set", int()),
            ("tasks", arr(edge.clone())),
            ("collected_tasks", arr(edge)),
            ("collisions_vehicle", int()),
        ]),
    )
}

/// Check `v` against the JSON-schema subset used above (type, properties, required, items).
pub fn validate(schema: &Value, v: &Value, at: &str) -> Result<(), String> {
    if let Some(t) = schema.get("type").and_then(Value::as_str) {
        let ok = match t {
            "object" => v.is_object(),
            "array" => v.is_array(),
            "number" => v.is_number(),
            "integer" => v.is_i64() || v.is_u64(),
            "string" => v.is_string(),
            "boolean" => v.is_boolean(),
            _ => true,
        };
        if !ok {
            return Err(format!("{at}: expected {t}, found {v}"));
        }
    }
    if let Some(req) = schema.get("required").and_then(Value::as_array) {
        for k in req.iter().filter_map(Value::as_str) {
            if v.get(k).is_none() {
                return Err(format!("{at}: missing field {k:?}"));
            }
        }
    }
    if let Some(props) = schema.get("properties").and_then(Value::as_object) {
        for (k, s) in props {
            if let Some(x) = v.get(k) {
                validate(s, x, &format!("{at}.{k}"))?;
            }
        }
    }
    if let (Some(items), Some(xs)) = (schema.get("items"), v.as_array()) {
        for (i, x) in xs.iter().enumerate() {
            validate(items, x, &format!("{at}[{i}]"))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_and_mistyped_fields_are_named() {
        let s = route();
        let good = json!({
            "version": 1, "reason": 0, "decision_for": 0, "waypoints": [1, 2],
            "edge_expected_s": [10.0], "weight": 3.0, "t_route_s": 10.0, "t_available_s": 20.0,
            "cost": 1.0, "cpu_ms": 0.5, "feasible": true,
        });
        assert!(validate(&s, &good, "m").is_ok());
        let mut missing = good.clone();
        missing.as_object_mut().unwrap().remove("weight");
        assert!(validate(&s, &missing, "m").unwrap_err().contains("weight"));
        let mut mistyped = good.clone();
        mistyped["waypoints"][1] = json!("two");
        let e = validate(&s, &mistyped, "m").unwrap_err();
        assert!(
            e.contains("m.waypoints[1]") && e.contains("expected integer"),
            "{e}"
        );
    }
}
