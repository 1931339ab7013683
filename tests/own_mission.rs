//! Your own mission: geographic missions from GeoJSON (the repository's example and one built
//! here, on the other side of the world) fly clear of every charted limit and go back out to
//! the field's tools; broken files are refused naming the feature; Nav2 route graphs import.
//!
//! Every check of what was flown uses geodesy written here, independently of the stack's
//! (ECEF distances between geodetic points, point-in-polygon and bilinear grid sampling in
//! degrees).

mod common;

use std::path::{Path, PathBuf};
use std::time::Duration;

use common::{TIMING_FIELDS, json, stack, strip, temp_dir};
use serde_json::{Value, json};

const T: Duration = Duration::from_secs(240);

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

// ------------------------------------------------------------------------------------------
// Independent geodesy and grid sampling.

const A: f64 = 6_378_137.0;
const F: f64 = 1.0 / 298.257_223_563;

fn ecef(lon: f64, lat: f64, h: f64) -> [f64; 3] {
    let e2 = F * (2.0 - F);
    let (p, l) = (lat.to_radians(), lon.to_radians());
    let n = A / (1.0 - e2 * p.sin().powi(2)).sqrt();
    [
        (n + h) * p.cos() * l.cos(),
        (n + h) * p.cos() * l.sin(),
        (n * (1.0 - e2) + h) * p.sin(),
    ]
}

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn inside(p: [f64; 2], ring: &[[f64; 2]]) -> bool {
    let mut c = false;
    for w in ring.windows(2) {
        let (a, b) = (w[0], w[1]);
        if (a[1] > p[1]) != (b[1] > p[1])
            && p[0] < a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0])
        {
            c = !c;
        }
    }
    c
}

/// An ESRI ASCII grid (corner origin, square cells), sampled bilinearly between centres.
struct Grid {
    ncols: usize,
    nrows: usize,
    x0: f64,
    y0: f64,
    cell: f64,
    rows_north_first: Vec<f64>,
}

impl Grid {
    fn read(text: &str) -> Grid {
        let mut it = text.split_whitespace();
        let mut header = std::collections::HashMap::new();
        for _ in 0..6 {
            let k = it.next().unwrap().to_ascii_lowercase();
            header.insert(k, it.next().unwrap().parse::<f64>().unwrap());
        }
        let cell = header["cellsize"];
        Grid {
            ncols: header["ncols"] as usize,
            nrows: header["nrows"] as usize,
            x0: header["xllcorner"] + 0.5 * cell,
            y0: header["yllcorner"] + 0.5 * cell,
            cell,
            rows_north_first: it.map(|v| v.parse().unwrap()).collect(),
        }
    }
    fn elevation(&self, lon: f64, lat: f64) -> f64 {
        let fx = ((lon - self.x0) / self.cell).clamp(0.0, (self.ncols - 1) as f64);
        let fy = ((lat - self.y0) / self.cell).clamp(0.0, (self.nrows - 1) as f64);
        let (c0, r0) = (fx.floor() as usize, fy.floor() as usize);
        let (c1, r1) = ((c0 + 1).min(self.ncols - 1), (r0 + 1).min(self.nrows - 1));
        let at = |c: usize, r: usize| self.rows_north_first[(self.nrows - 1 - r) * self.ncols + c];
        let (tx, ty) = (fx - c0 as f64, fy - r0 as f64);
        let s = at(c0, r0) + (at(c1, r0) - at(c0, r0)) * tx;
        let n = at(c0, r1) + (at(c1, r1) - at(c0, r1)) * tx;
        s + (n - s) * ty
    }
}

// ------------------------------------------------------------------------------------------
// A survey built here: another hemisphere, another layout.

/// A survey south-east of Hobart (−43.2°, 147.6°) laid out in metres east/north of its
/// start and written in degrees with a local scale; a slope deepening eastwards with a
/// seamount under the task line 4-5, a keep-out band across the middle of the field with a
/// gap to the north, charted obstacles of all three kinds.
fn southern_survey(dir: &Path) -> PathBuf {
    let (lat0, lon0) = (-43.2f64, 147.6f64);
    let m_lat = 111_140.0;
    let m_lon = 111_320.0 * lat0.to_radians().cos();
    let ll = |e: f64, n: f64| json!([lon0 + e / m_lon, lat0 + n / m_lat]);
    let floor = |e: f64, n: f64| {
        80.0 + 0.01 * e + 0.002 * n
            - 70.0
                * (-((e - 3500.0).powi(2) + (n - 2700.0).powi(2)) / (2.0 * 350.0f64.powi(2))).exp()
    };
    let wps = [
        (1, 0.0, 0.0, 25.0),
        (2, 2000.0, -600.0, 40.0),
        (3, 4200.0, -300.0, 50.0),
        (4, 4500.0, 1700.0, 55.0),
        (5, 2500.0, 3700.0, 55.0),
        (6, 600.0, 3000.0, 35.0),
        (7, 2300.0, 1500.0, 45.0),
        (8, -300.0, 1200.0, 20.0),
    ];
    let mut features = Vec::new();
    for (id, e, n, d) in wps {
        let mut p = json!({"role": "waypoint", "id": id, "depth_m": d});
        if id == 1 {
            p["start"] = json!(true);
        }
        if id == 8 {
            p["destination"] = json!(true);
        }
        features.push(json!({"type": "Feature", "geometry": {"type": "Point", "coordinates": ll(e, n)}, "properties": p}));
    }
    let pos = |id: u32| wps.iter().find(|w| w.0 == id).map(|w| (w.1, w.2)).unwrap();
    for (a, b, w) in [
        (2, 3, 7.0),
        (3, 4, 4.0),
        (4, 5, 9.0),
        (5, 6, 5.0),
        (7, 4, 2.0),
    ] {
        let (pa, pb) = (pos(a), pos(b));
        features.push(json!({"type": "Feature",
            "geometry": {"type": "LineString", "coordinates": [ll(pa.0, pa.1), ll(pb.0, pb.1)]},
            "properties": {"role": "task", "from": a, "to": b, "weight": w}}));
    }
    for (kind, e, n, d, r, extra) in [
        ("static", 3100.0, -450.0, 45.0, 45.0, json!({})),
        ("static", 4350.0, 700.0, 52.0, 35.0, json!({})),
        (
            "uncertain",
            3300.0,
            2900.0,
            50.0,
            30.0,
            json!({"radius_sigma_m": 4.0}),
        ),
        (
            "moving",
            1500.0,
            3300.0,
            40.0,
            20.0,
            json!({"velocity_mps": [0.04, -0.03]}),
        ),
        (
            "moving",
            3800.0,
            1000.0,
            50.0,
            25.0,
            json!({"velocity_mps": [-0.03, 0.02, 0.0]}),
        ),
    ] {
        let mut p = json!({"role": "obstacle", "kind": kind, "depth_m": d, "radius_m": r});
        for (k, v) in extra.as_object().unwrap() {
            p[k] = v.clone();
        }
        features.push(json!({"type": "Feature", "geometry": {"type": "Point", "coordinates": ll(e, n)}, "properties": p}));
    }
    let band = [
        (800.0, 1900.0),
        (3600.0, 1900.0),
        (3600.0, 2300.0),
        (800.0, 2300.0),
        (800.0, 1900.0),
    ];
    features.push(json!({"type": "Feature",
        "geometry": {"type": "Polygon", "coordinates": [band.iter().map(|(e, n)| ll(*e, *n)).collect::<Vec<_>>()]},
        "properties": {"role": "keep_out", "name": "cable corridor"}}));
    let doc = json!({
        "type": "FeatureCollection",
        "mission": {"name": "hobart-survey", "budget": {"t_available_s": 6000},
                    "seafloor": {"grid": "bathy.asc", "min_altitude_m": 6}},
        "features": features,
    });
    let file = dir.join("hobart.geojson");
    std::fs::write(&file, serde_json::to_string_pretty(&doc).unwrap()).unwrap();
    let cell = 0.0006;
    let (lon_min, lat_min) = (lon0 - 1500.0 / m_lon, lat0 - 2000.0 / m_lat);
    let ncols = (8000.0 / m_lon / cell).ceil() as usize;
    let nrows = (7500.0 / m_lat / cell).ceil() as usize;
    let mut asc = format!(
        "ncols {ncols}\nnrows {nrows}\nxllcorner {lon_min}\nyllcorner {lat_min}\ncellsize {cell}\nNODATA_value -9999\n"
    );
    for r in (0..nrows).rev() {
        let lat = lat_min + (r as f64 + 0.5) * cell;
        let row: Vec<String> = (0..ncols)
            .map(|c| {
                let lon = lon_min + (c as f64 + 0.5) * cell;
                format!("{:.2}", -floor((lon - lon0) * m_lon, (lat - lat0) * m_lat))
            })
            .collect();
        asc.push_str(&row.join(" "));
        asc.push('\n');
    }
    std::fs::write(dir.join("bathy.asc"), asc).unwrap();
    file
}

// ------------------------------------------------------------------------------------------

fn run(mission: &Path, out: &Path) -> Value {
    let o = stack(
        &[
            "run",
            "--lockstep",
            "--quiet",
            "--no-plots",
            "--mission",
            mission.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        T,
    );
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap()
}

/// The flown run in `out` against the file it came from, with independent geodesy.
fn check_flown(file: &Path, out: &Path, report: &Value) {
    let doc: Value = serde_json::from_str(&std::fs::read_to_string(file).unwrap()).unwrap();
    let features = doc["features"].as_array().unwrap();
    let role = |f: &Value| f["properties"]["role"].as_str().unwrap().to_string();
    let seafloor = &doc["mission"]["seafloor"];
    let grid = Grid::read(
        &std::fs::read_to_string(
            file.parent()
                .unwrap()
                .join(seafloor["grid"].as_str().unwrap()),
        )
        .unwrap(),
    );
    let min_alt = seafloor["min_altitude_m"].as_f64().unwrap();
    assert_eq!(report["collisions"], 0, "{}", report["collisions_by_kind"]);
    // The flown waypoints: the file's ids and its own degrees.
    let route: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("route.geojson")).unwrap()).unwrap();
    let flown = route["features"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["properties"]["role"] == "flown")
        .unwrap();
    let ids: Vec<u64> = flown["properties"]["waypoints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    let coords = flown["geometry"]["coordinates"].as_array().unwrap();
    assert_eq!(ids.len(), coords.len());
    assert!(ids.len() >= 3, "{ids:?}");
    for (id, c) in ids.iter().zip(coords) {
        let wp = features
            .iter()
            .find(|f| role(f) == "waypoint" && f["properties"]["id"] == *id)
            .unwrap();
        for k in 0..2 {
            let (got, want) = (
                c[k].as_f64().unwrap(),
                wp["geometry"]["coordinates"][k].as_f64().unwrap(),
            );
            assert!((got - want).abs() <= 1e-7, "waypoint {id}: {got} vs {want}");
        }
    }
    assert!(
        route["features"]
            .as_array()
            .unwrap()
            .iter()
            .any(|f| f["properties"]["role"] == "route" && f["properties"]["version"] == 1)
    );
    // The report's weight is the file's weights of the tasks flown.
    let mut pairs: Vec<(u64, u64)> = ids
        .windows(2)
        .map(|w| (w[0].min(w[1]), w[0].max(w[1])))
        .collect();
    pairs.dedup();
    let weight: f64 = features
        .iter()
        .filter(|f| role(f) == "task")
        .filter(|f| {
            let (a, b) = (
                f["properties"]["from"].as_u64().unwrap(),
                f["properties"]["to"].as_u64().unwrap(),
            );
            pairs.contains(&(a.min(b), a.max(b)))
        })
        .map(|f| f["properties"]["weight"].as_f64().unwrap())
        .sum();
    assert!(weight > 0.0);
    assert_eq!(report["total_weight"].as_f64().unwrap(), weight);
    // Every flown position: outside the zones, clear of every static obstacle, above the floor.
    let traj: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("trajectory.geojson")).unwrap())
            .unwrap();
    let points = traj["features"][0]["geometry"]["coordinates"]
        .as_array()
        .unwrap();
    assert_eq!(traj["features"][0]["properties"]["role"], "trajectory");
    assert!(points.len() > 100);
    let zones: Vec<Vec<[f64; 2]>> = features
        .iter()
        .filter(|f| role(f) == "keep_out")
        .map(|f| {
            f["geometry"]["coordinates"][0]
                .as_array()
                .unwrap()
                .iter()
                .map(|p| [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()])
                .collect()
        })
        .collect();
    assert!(!zones.is_empty());
    let statics: Vec<([f64; 3], f64)> = features
        .iter()
        .filter(|f| role(f) == "obstacle" && f["properties"]["kind"] == "static")
        .map(|f| {
            let c = &f["geometry"]["coordinates"];
            let p = &f["properties"];
            (
                ecef(
                    c[0].as_f64().unwrap(),
                    c[1].as_f64().unwrap(),
                    -p["depth_m"].as_f64().unwrap(),
                ),
                p["radius_m"].as_f64().unwrap(),
            )
        })
        .collect();
    let (mut lowest, mut nearest) = (f64::INFINITY, f64::INFINITY);
    for p in points {
        let (lon, lat, z) = (
            p[0].as_f64().unwrap(),
            p[1].as_f64().unwrap(),
            p[2].as_f64().unwrap(),
        );
        assert!(
            !zones.iter().any(|r| inside([lon, lat], r)),
            "({lon}, {lat}) inside a keep-out zone"
        );
        let here = ecef(lon, lat, z);
        for (c, r) in &statics {
            nearest = nearest.min(distance(here, *c) - r);
        }
        lowest = lowest.min(-grid.elevation(lon, lat) - (-z));
    }
    assert!(nearest > 0.0, "came {nearest} m inside a static obstacle");
    assert!(
        lowest >= min_alt,
        "flew {lowest} m above the seafloor, under {min_alt}"
    );
}

fn check_exports(out: &Path, dir: &Path) {
    let route: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("route.geojson")).unwrap()).unwrap();
    let flown = route["features"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["properties"]["role"] == "flown")
        .unwrap()
        .clone();
    let plan = dir.join("route.plan");
    let o = stack(
        &[
            "mission",
            "export",
            out.to_str().unwrap(),
            "--format",
            "qgc-plan",
            "--out",
            plan.to_str().unwrap(),
        ],
        T,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let p: Value = serde_json::from_str(&std::fs::read_to_string(&plan).unwrap()).unwrap();
    assert_eq!(
        (p["fileType"].as_str(), p["version"].as_u64()),
        (Some("Plan"), Some(1))
    );
    let items = p["mission"]["items"].as_array().unwrap();
    let coords = flown["geometry"]["coordinates"].as_array().unwrap();
    assert_eq!(items.len(), coords.len());
    for (item, c) in items.iter().zip(coords) {
        assert_eq!(
            (item["type"].as_str(), item["command"].as_u64()),
            (Some("SimpleItem"), Some(16))
        );
        let params = item["params"].as_array().unwrap();
        assert!(
            (params[4].as_f64().unwrap() - c[1].as_f64().unwrap()).abs() < 1e-9,
            "latitude"
        );
        assert!(
            (params[5].as_f64().unwrap() - c[0].as_f64().unwrap()).abs() < 1e-9,
            "longitude"
        );
        assert!(
            params[6].as_f64().unwrap() <= 0.0,
            "altitude is minus the depth"
        );
    }
    let home = &p["mission"]["plannedHomePosition"];
    assert!((home[0].as_f64().unwrap() - coords[0][1].as_f64().unwrap()).abs() < 1e-9);
    let kml = dir.join("route.kml");
    let o = stack(
        &[
            "mission",
            "export",
            out.to_str().unwrap(),
            "--format",
            "kml",
            "--out",
            kml.to_str().unwrap(),
        ],
        T,
    );
    assert!(o.status.success());
    let text = std::fs::read_to_string(&kml).unwrap();
    assert!(
        text.starts_with("<?xml")
            && text.contains("<kml xmlns=\"http://www.opengis.net/kml/2.2\">")
    );
    assert!(text.matches("<Placemark>").count() > coords.len());
}

#[test]
fn geographic_missions_fly_clear_of_every_charted_limit_and_go_back_to_gis() {
    let dir = temp_dir("geo");
    let southern = southern_survey(&dir);
    for file in [repo("missions/monterey-survey.geojson"), southern] {
        let v = stack(&["validate", file.to_str().unwrap()], T);
        assert_eq!(
            v.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&v.stderr)
        );
        let out = dir.join(format!(
            "run-{}",
            file.file_stem().unwrap().to_string_lossy()
        ));
        let report = run(&file, &out);
        check_flown(&file, &out, &report);
        check_exports(&out, &dir);
        // The same mission through `mission import`: the TOML flies to the same report.
        let toml = dir.join(format!(
            "{}.toml",
            file.file_stem().unwrap().to_string_lossy()
        ));
        let o = stack(
            &[
                "mission",
                "import",
                file.to_str().unwrap(),
                "--out",
                toml.to_str().unwrap(),
            ],
            T,
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let again = run(
            &toml,
            &dir.join(format!(
                "{}-toml",
                out.file_name().unwrap().to_string_lossy()
            )),
        );
        assert_eq!(
            strip(&again, &[TIMING_FIELDS]),
            strip(&report, &[TIMING_FIELDS]),
            "{}",
            file.display()
        );
    }
}

/// The example mission with one thing broken, as GeoJSON text.
fn broken(edit: impl Fn(&mut Value)) -> String {
    let mut doc: Value = serde_json::from_str(
        &std::fs::read_to_string(repo("missions/monterey-survey.geojson")).unwrap(),
    )
    .unwrap();
    edit(&mut doc);
    serde_json::to_string_pretty(&doc).unwrap()
}

fn feature<'a>(doc: &'a mut Value, role: &str, id: Option<u64>) -> &'a mut Value {
    doc["features"]
        .as_array_mut()
        .unwrap()
        .iter_mut()
        .find(|f| {
            f["properties"]["role"] == role && id.is_none_or(|id| f["properties"]["id"] == id)
        })
        .unwrap()
}

#[test]
fn broken_geojson_missions_exit_2_naming_the_feature_and_property() {
    let dir = temp_dir("geo-bad");
    std::fs::copy(
        repo("missions/monterey-bathy.asc"),
        dir.join("monterey-bathy.asc"),
    )
    .unwrap();
    let grid = std::fs::read_to_string(repo("missions/monterey-bathy.asc")).unwrap();
    let mut lines: Vec<String> = grid.lines().map(str::to_string).collect();
    lines[8].push_str(" abc");
    std::fs::write(dir.join("broken.asc"), lines.join("\n")).unwrap();
    let good = broken(|_| {});
    let cases: Vec<(&str, String, &[&str])> = vec![
        (
            "unknown-waypoint",
            broken(|d| feature(d, "task", None)["properties"]["to"] = json!(99)),
            &["feature 12", "`to`", "99"],
        ),
        (
            "duplicate-id",
            broken(|d| feature(d, "waypoint", Some(5))["properties"]["id"] = json!(4)),
            &["feature 4 (id 4)", "`id`"],
        ),
        (
            "out-of-range",
            broken(|d| {
                feature(d, "waypoint", Some(3))["geometry"]["coordinates"] = json!([-221.9, 36.8])
            }),
            &["feature 2 (id 3)", "`coordinates`", "out of range"],
        ),
        (
            "zero-weight",
            broken(|d| feature(d, "task", None)["properties"]["weight"] = json!(0)),
            &["feature 12", "`weight`"],
        ),
        (
            "negative-radius",
            broken(|d| feature(d, "obstacle", None)["properties"]["radius_m"] = json!(-3)),
            &["feature 18", "`radius_m`"],
        ),
        (
            "no-start",
            broken(|d| {
                feature(d, "waypoint", Some(1))["properties"]
                    .as_object_mut()
                    .unwrap()
                    .remove("start");
            }),
            &["start"],
        ),
        (
            "two-starts",
            broken(|d| feature(d, "waypoint", Some(7))["properties"]["start"] = json!(true)),
            &["feature 6 (id 7)", "`start`"],
        ),
        (
            "moving-without-velocity",
            broken(|d| {
                let f = d["features"]
                    .as_array_mut()
                    .unwrap()
                    .iter_mut()
                    .find(|f| f["properties"]["kind"] == "moving")
                    .unwrap();
                f["properties"]
                    .as_object_mut()
                    .unwrap()
                    .remove("velocity_mps");
            }),
            &["moving obstacle", "`velocity_mps`"],
        ),
        (
            "unclosed-polygon",
            broken(|d| {
                feature(d, "keep_out", None)["geometry"]["coordinates"][0]
                    .as_array_mut()
                    .unwrap()
                    .pop();
            }),
            &["keep-out", "`coordinates`", "not closed"],
        ),
        (
            "waypoint-in-keep-out",
            broken(|d| {
                let ring = feature(d, "keep_out", None)["geometry"]["coordinates"][0].clone();
                let c =
                    [0, 1].map(|k| (0..4).map(|i| ring[i][k].as_f64().unwrap()).sum::<f64>() / 4.0);
                feature(d, "waypoint", Some(9))["geometry"]["coordinates"] = json!(c);
            }),
            &["feature 8 (id 9)", "keep-out zone"],
        ),
        (
            "missing-grid",
            broken(|d| d["mission"]["seafloor"]["grid"] = json!("nonexistent.asc")),
            &["seafloor.grid", "nonexistent.asc"],
        ),
        (
            "malformed-grid",
            broken(|d| d["mission"]["seafloor"]["grid"] = json!("broken.asc")),
            &["seafloor.grid", "broken.asc", "line"],
        ),
        (
            "below-the-seafloor-limit",
            broken(|d| feature(d, "waypoint", Some(4))["properties"]["depth_m"] = json!(148)),
            &["feature 3 (id 4)", "`depth_m`", "seafloor"],
        ),
        (
            "malformed-json",
            format!("{},,", &good[..good.len() / 2]),
            &["malformed JSON", ":"],
        ),
        (
            "unknown-role",
            broken(|d| feature(d, "obstacle", None)["properties"]["role"] = json!("buoy")),
            &["feature 18", "`role`", "buoy"],
        ),
    ];
    for (name, text, says) in cases {
        let file = dir.join(format!("{name}.geojson"));
        std::fs::write(&file, &text).unwrap();
        let v = stack(&["validate", file.to_str().unwrap()], T);
        let err = String::from_utf8_lossy(&v.stderr).to_string();
        assert_eq!(v.status.code(), Some(2), "{name}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{name}: one line: {err}");
        for s in says {
            assert!(err.contains(s), "{name}: no {s:?} in {err}");
        }
        assert!(!err.contains("panicked"), "{name}: {err}");
        // Nothing written: neither an imported mission nor a run.
        let out = dir.join(format!("{name}.toml"));
        let i = stack(
            &[
                "mission",
                "import",
                file.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ],
            T,
        );
        assert_eq!(i.status.code(), Some(2), "{name}");
        assert!(!out.exists(), "{name}: {} was written", out.display());
        let run_dir = dir.join(format!("{name}-run"));
        let r = stack(
            &[
                "run",
                "--quiet",
                "--mission",
                file.to_str().unwrap(),
                "--out",
                run_dir.to_str().unwrap(),
            ],
            T,
        );
        assert_eq!(r.status.code(), Some(2), "{name}");
        assert!(!run_dir.exists(), "{name}: a run directory was made");
    }
}

/// A Nav2 route graph as the Route Server's files lay it out: nodes numbered from 0, edges
/// both ways as MultiLineStrings without coordinates, task weights and depths in metadata.
fn nav2_graph(dir: &Path) -> PathBuf {
    let nodes: Vec<(u64, f64, f64)> = (0..8)
        .map(|k| {
            let a = f64::from(k as u32) * std::f64::consts::TAU / 8.0;
            (k, 2500.0 * a.cos(), 2500.0 * a.sin())
        })
        .chain([(8, 0.0, 0.0)])
        .collect();
    let mut features: Vec<Value> = nodes
        .iter()
        .map(|(id, x, y)| {
            let mut p = json!({"id": id, "frame": "map"});
            if id % 2 == 0 {
                p["metadata"] = json!({"depth_m": 30.0 + *id as f64});
            }
            json!({"type": "Feature", "geometry": {"type": "Point", "coordinates": [x, y]}, "properties": p})
        })
        .collect();
    let mut edge_id = 100;
    let mut edge = |a: u64, b: u64, weight: Option<f64>| {
        for (s, e) in [(a, b), (b, a)] {
            let mut p =
                json!({"id": edge_id, "startid": s, "endid": e, "cost": 0.0, "overridable": true});
            if let Some(w) = weight {
                p["metadata"] = json!({"weight": w});
            }
            edge_id += 1;
            features.push(json!({"type": "Feature", "geometry": {"type": "MultiLineString"}, "properties": p}));
        }
    };
    for k in 0..8 {
        edge(
            k,
            (k + 1) % 8,
            if k % 3 == 0 {
                Some(5.0 + k as f64)
            } else {
                None
            },
        );
        edge(k, 8, None);
    }
    let file = dir.join("route_graph.geojson");
    let doc = json!({"type": "FeatureCollection", "crs": {"type": "name", "properties": {"name": "urn:ogc:def:crs:EPSG::3857"}}, "features": features});
    std::fs::write(&file, serde_json::to_string_pretty(&doc).unwrap()).unwrap();
    file
}

#[test]
fn a_nav2_route_graph_imports_and_flies() {
    let dir = temp_dir("nav2");
    let graph = nav2_graph(&dir);
    let toml = dir.join("nav2.toml");
    let o = stack(
        &[
            "mission",
            "import",
            graph.to_str().unwrap(),
            "--start",
            "0",
            "--destination",
            "4",
            "--out",
            toml.to_str().unwrap(),
        ],
        T,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = json(&["scenario", "--mission", toml.to_str().unwrap(), "--json"]);
    // Nine nodes, the ring and the spokes once each (listed both ways in the file), the three
    // weighted ring edges as tasks; Nav2's node 0 is the stack's waypoint 1.
    assert_eq!(s["waypoints"].as_array().unwrap().len(), 9);
    assert_eq!(s["edges"].as_array().unwrap().len(), 16);
    assert_eq!(s["tasks"].as_array().unwrap().len(), 3);
    assert_eq!(
        (s["start"].as_u64(), s["destination"].as_u64()),
        (Some(1), Some(5))
    );
    let w1 = &s["waypoints"][1];
    assert!(
        (w1["x"].as_f64().unwrap() - 2500.0 * (std::f64::consts::TAU / 8.0).cos()).abs() < 1e-6
    );
    assert_eq!(
        w1["z"].as_f64().unwrap(),
        10.0,
        "the default depth where metadata gives none"
    );
    assert_eq!(
        s["waypoints"][2]["z"].as_f64().unwrap(),
        32.0,
        "metadata.depth_m"
    );
    let out = dir.join("run");
    let report = run(&toml, &out);
    assert_eq!(report["success"], true);
    assert!(
        report["total_weight"].as_f64().unwrap() > 0.0,
        "{}",
        report["total_weight"]
    );
    // Bad ids are refused naming the flag.
    let o = stack(
        &[
            "mission",
            "import",
            graph.to_str().unwrap(),
            "--start",
            "0",
            "--destination",
            "42",
            "--out",
            dir.join("x.toml").to_str().unwrap(),
        ],
        T,
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--destination: node 42"));
    assert!(!dir.join("x.toml").exists());
}
