//! File formats at the edge: what comes in from the field's tools becomes the one mission
//! model ([`shared_types::Mission`], whose world is built by `Scenario::generate`), and what a
//! run leaves goes back out in their formats. Nothing inside the stack sees a format.
//!
//! * in: TOML missions (the native file), GeoJSON missions ([`geojson_mission`]), Nav2 route
//!   graphs ([`nav2`]);
//! * out: GeoJSON route and trajectory ([`geojson_out`]), KML ([`kml`]), QGroundControl plans
//!   ([`qgc`]);
//! * the fleet's first shares of the tasks ([`allocation`]).
//!
//! A leaf beside `args` and `exit`: it imports no other module of the binary but `exit`.

pub mod allocation;
pub mod geojson_mission;
pub mod geojson_out;
pub mod json_toml;
pub mod kml;
pub mod nav2;
pub mod qgc;
pub mod run_geo;

use std::path::Path;

use shared_types::Mission;

use crate::exit::Failure;

/// Whether `path` names a GeoJSON file (by its extension).
pub fn is_geojson(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("geojson") || e.eq_ignore_ascii_case("json"))
}

/// Read a mission file of any format the stack takes (by extension: `.geojson`/`.json` a
/// GeoJSON mission, anything else TOML); `None` gives the embedded default.
pub fn load_mission(path: Option<&Path>) -> Result<Mission, Failure> {
    match path {
        Some(p) if is_geojson(p) => geojson_mission::read(p),
        _ => Ok(Mission::load(path)?),
    }
}
