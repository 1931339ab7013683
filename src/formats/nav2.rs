//! Nav2 route graphs in (the GeoJSON layout of the Nav2 Route Server's graph files): nodes
//! are `Point` features with an integer `id` (Nav2 numbers from 0), edges `MultiLineString`
//! features with `startid` and `endid` (directed, usually listed both ways; their geometry
//! may have no coordinates). Coordinates are metres of the graph's frame, x east and y north.
//!
//! An edge whose `metadata` has a positive `weight` is a task (one task per pair, the larger
//! weight when both directions carry one); a node's depth is its `metadata.depth_m`, else the
//! default depth. The graph is exactly the edges (undirected); the mission draws no random
//! obstacles. The rest comes from the embedded default mission, with a budget that leaves
//! room for every task unless one is given.

use std::collections::BTreeMap;

use serde_json::Value;
use shared_types::Mission;
use shared_types::mission::{
    EdgeSpec, MissionSource, TaskEntry, TaskSpec, WaypointEntry, WaypointsSpec,
};

/// What a Nav2 graph import needs beside the file.
#[derive(Debug, Clone)]
pub struct Nav2Options {
    pub start: u64,
    pub destination: u64,
    /// Depth of nodes without `metadata.depth_m`.
    pub depth_m: f64,
    /// The time budget; `None`: twice the time of the start-to-destination path plus every
    /// task flown out and back, and at least the paper's 9000 s.
    pub t_available_s: Option<f64>,
}

#[derive(Debug, thiserror::Error)]
pub enum Nav2Error {
    #[error("{origin}:{line}:{column}: malformed JSON: {message}")]
    Json {
        origin: String,
        line: usize,
        column: usize,
        message: String,
    },
    #[error("{origin}: {message}")]
    Graph { origin: String, message: String },
}

/// Nodes (Nav2 id → ([x, y], depth if given)) and directed edges (start, end, task weight or
/// 0, feature index).
type Graph = (
    BTreeMap<u64, ([f64; 2], Option<f64>)>,
    Vec<(u64, u64, f64, usize)>,
);

/// The mission of a Nav2 route graph.
pub fn parse(text: &str, origin: &str, opts: &Nav2Options) -> Result<Mission, Nav2Error> {
    let (nodes, edges) = read_graph(text, origin)?;
    to_mission(&nodes, &edges, origin, opts)
}

fn read_graph(text: &str, origin: &str) -> Result<Graph, Nav2Error> {
    let fail = |message: String| Nav2Error::Graph {
        origin: origin.into(),
        message,
    };
    let doc: Value = serde_json::from_str(text).map_err(|e| Nav2Error::Json {
        origin: origin.into(),
        line: e.line(),
        column: e.column(),
        message: e.to_string(),
    })?;
    let features = doc
        .get("features")
        .and_then(Value::as_array)
        .ok_or_else(|| fail("a FeatureCollection with `features` is needed".into()))?;
    let mut nodes: BTreeMap<u64, ([f64; 2], Option<f64>)> = BTreeMap::new();
    let mut edges: Vec<(u64, u64, f64, usize)> = Vec::new();
    for (i, f) in features.iter().enumerate() {
        let props = f.get("properties").and_then(Value::as_object);
        let gtype = f
            .get("geometry")
            .and_then(|g| g.get("type"))
            .and_then(Value::as_str);
        let Some(props) = props else {
            return Err(fail(format!("feature {i}: no properties")));
        };
        let uint = |k: &str| props.get(k).and_then(Value::as_u64);
        let weight = props
            .get("metadata")
            .and_then(|m| m.get("weight"))
            .and_then(Value::as_f64);
        match gtype {
            Some("Point") => {
                let id = uint("id")
                    .ok_or_else(|| fail(format!("feature {i}: a node needs an integer `id`")))?;
                let c = f["geometry"]["coordinates"]
                    .as_array()
                    .filter(|c| c.len() >= 2)
                    .and_then(|c| Some([c[0].as_f64()?, c[1].as_f64()?]))
                    .filter(|c| c.iter().all(|x| x.is_finite()))
                    .ok_or_else(|| {
                        fail(format!(
                            "feature {i} (node {id}): coordinates [x, y] in metres are needed"
                        ))
                    })?;
                let depth = props
                    .get("metadata")
                    .and_then(|m| m.get("depth_m"))
                    .and_then(Value::as_f64);
                if let Some(d) = depth
                    && !(d.is_finite() && d >= 0.0)
                {
                    return Err(fail(format!(
                        "feature {i} (node {id}): metadata.depth_m must be >= 0, got {d}"
                    )));
                }
                if nodes.insert(id, (c, depth)).is_some() {
                    return Err(fail(format!("feature {i}: node id {id} is given twice")));
                }
            }
            Some("MultiLineString") | Some("LineString") => {
                let (a, b) = (uint("startid"), uint("endid"));
                let (Some(a), Some(b)) = (a, b) else {
                    return Err(fail(format!(
                        "feature {i}: an edge needs integer `startid` and `endid`"
                    )));
                };
                if let Some(w) = weight
                    && !w.is_finite()
                {
                    return Err(fail(format!("feature {i}: metadata.weight must be finite")));
                }
                edges.push((a, b, weight.unwrap_or(0.0), i));
            }
            other => {
                return Err(fail(format!(
                    "feature {i}: a Point (node) or MultiLineString (edge) is expected, got {}",
                    other.unwrap_or("no geometry")
                )));
            }
        }
    }
    Ok((nodes, edges))
}

fn to_mission(
    nodes: &BTreeMap<u64, ([f64; 2], Option<f64>)>,
    edges: &[(u64, u64, f64, usize)],
    origin: &str,
    opts: &Nav2Options,
) -> Result<Mission, Nav2Error> {
    let fail = |message: String| Nav2Error::Graph {
        origin: origin.into(),
        message,
    };
    // Nav2 ids in order become the stack's 1..=n.
    let index: BTreeMap<u64, u32> = nodes
        .keys()
        .enumerate()
        .map(|(k, id)| (*id, k as u32 + 1))
        .collect();
    let node = |id: u64, what: &str| {
        index
            .get(&id)
            .copied()
            .ok_or_else(|| fail(format!("{what}: node {id} is not in the graph")))
    };
    let mut pairs: BTreeMap<(u32, u32), f64> = BTreeMap::new();
    for (a, b, w, i) in edges {
        let (x, y) = (
            node(*a, &format!("feature {i}"))?,
            node(*b, &format!("feature {i}"))?,
        );
        if x == y {
            continue;
        }
        let e = pairs.entry((x.min(y), x.max(y))).or_insert(0.0);
        *e = e.max(*w);
    }
    let start = node(opts.start, "--start")?;
    let destination = node(opts.destination, "--destination")?;
    let mut m = Mission::paper().map_err(|e| fail(e.to_string()))?;
    m.name = std::path::Path::new(origin)
        .file_stem()
        .map_or("nav2-graph".into(), |s| s.to_string_lossy().to_string());
    m.field = None;
    m.graph.waypoints = WaypointsSpec::List(
        nodes
            .iter()
            .map(|(id, (c, depth))| WaypointEntry {
                id: index[id],
                label: Some(id.to_string()),
                x_m: Some(c[0]),
                y_m: Some(c[1]),
                lat_deg: None,
                lon_deg: None,
                depth_m: depth.unwrap_or(opts.depth_m),
            })
            .collect(),
    );
    m.graph.start = start;
    m.graph.destination = destination;
    m.graph.edges = EdgeSpec::List {
        pairs: pairs.keys().map(|&(a, b)| [a, b]).collect(),
    };
    let tasks: Vec<TaskEntry> = pairs
        .iter()
        .filter(|(_, w)| **w > 0.0)
        .map(|(&(a, b), &w)| TaskEntry {
            from: a,
            to: b,
            weight: w,
        })
        .collect();
    let pos = |id: u32| {
        let (c, d) = nodes
            .iter()
            .find(|(k, _)| index[k] == id)
            .map(|(_, v)| *v)
            .unwrap_or(([0.0; 2], None));
        [c[0], c[1], d.unwrap_or(opts.depth_m)]
    };
    let speed = m.vehicle.speed_mps;
    let len = |a: [f64; 3], b: [f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    let tour: f64 = tasks
        .iter()
        .map(|t| 2.0 * len(pos(t.from), pos(t.to)) + len(pos(start), pos(t.from)))
        .sum::<f64>()
        + len(pos(start), pos(destination));
    m.budget.t_available_s = opts
        .t_available_s
        .unwrap_or_else(|| (2.0 * tour / speed).max(9000.0));
    m.tasks = TaskSpec::List { list: tasks };
    m.obstacles.generate = Some(false);
    // Through the one validation path, as a file would be.
    let text = m.to_toml_string().map_err(|e| fail(e.to_string()))?;
    Mission::from_toml_str(&text, &MissionSource::File(origin.into()))
        .map_err(|e| fail(e.to_string()))
}
