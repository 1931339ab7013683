//! KML 2.2 out, for Google Earth: one Placemark per waypoint, the route flown and the
//! trajectory as LineStrings (altitude = −depth, absolute), keep-out zones as Polygons.
//! Small enough to write by hand; every text is XML-escaped.

use std::fmt::Write;

use super::run_geo::RunGeo;

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
        .replace('\'', "&apos;")
}

fn coords(points: impl Iterator<Item = (f64, f64, f64)>) -> String {
    points
        .map(|(lon, lat, alt)| format!("{lon:.9},{lat:.9},{alt:.2}"))
        .collect::<Vec<_>>()
        .join(" ")
}

pub fn document(run: &RunGeo) -> String {
    let mut k = String::new();
    let _ = writeln!(k, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(k, r#"<kml xmlns="http://www.opengis.net/kml/2.2">"#);
    let _ = writeln!(k, "<Document><name>{}</name>", escape(&run.name));
    let _ = writeln!(
        k,
        "<Style id=\"route\"><LineStyle><color>ff00a5ff</color><width>3</width></LineStyle></Style>"
    );
    let _ = writeln!(
        k,
        "<Style id=\"trajectory\"><LineStyle><color>ffffff00</color><width>2</width></LineStyle></Style>"
    );
    let _ = writeln!(
        k,
        "<Style id=\"keep_out\"><LineStyle><color>ff0000ff</color></LineStyle><PolyStyle><color>400000ff</color></PolyStyle></Style>"
    );
    for w in &run.waypoints {
        let _ = writeln!(
            k,
            "<Placemark><name>{}</name><description>waypoint {} at {:.1} m depth</description><Point><altitudeMode>absolute</altitudeMode><coordinates>{}</coordinates></Point></Placemark>",
            escape(&w.label),
            escape(&w.label),
            w.depth_m,
            coords(std::iter::once((w.at.lon_deg, w.at.lat_deg, -w.depth_m)))
        );
    }
    let flown = run
        .flown
        .iter()
        .filter_map(|id| run.waypoint(*id))
        .map(|w| (w.at.lon_deg, w.at.lat_deg, -w.depth_m));
    let _ = writeln!(
        k,
        "<Placemark><name>route flown</name><description>weight {}</description><styleUrl>#route</styleUrl><LineString><altitudeMode>absolute</altitudeMode><coordinates>{}</coordinates></LineString></Placemark>",
        run.total_weight,
        coords(flown)
    );
    if !run.trajectory.is_empty() {
        let _ = writeln!(
            k,
            "<Placemark><name>trajectory</name><styleUrl>#trajectory</styleUrl><LineString><altitudeMode>absolute</altitudeMode><coordinates>{}</coordinates></LineString></Placemark>",
            coords(
                run.trajectory
                    .iter()
                    .map(|(_, p, d)| (p.lon_deg, p.lat_deg, -d))
            )
        );
    }
    for (name, ring) in &run.keep_out {
        let _ = writeln!(
            k,
            "<Placemark><name>{}</name><styleUrl>#keep_out</styleUrl><Polygon><outerBoundaryIs><LinearRing><coordinates>{}</coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark>",
            escape(name),
            coords(ring.iter().map(|p| (p.lon_deg, p.lat_deg, 0.0)))
        );
    }
    let _ = writeln!(k, "</Document></kml>");
    k
}
