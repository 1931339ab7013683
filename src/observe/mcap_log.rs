//! `mission.mcap`: the [`super::scene`] frames written by the Foxglove SDK's MCAP writer, and
//! `check-log`, which reads a log back and checks every message.
//!
//! The writer runs in the launcher, from the same iceoryx2 topics the planners use: the roles
//! are never slowed by logging.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use foxglove::messages::{Log, PoseInFrame, PosesInFrame, SceneUpdate};
use foxglove::{Decode, McapWriteOptions, McapWriter, McapWriterHandle};
use serde_json::Value;

use super::raw_schema::validate;
use super::scene::{Channels, Frame, Topic};

#[derive(Debug, thiserror::Error)]
pub enum LogError {
    #[error("mission log {0}: {1}")]
    Io(String, String),
    #[error(transparent)]
    Encode(#[from] super::scene::EncodeError),
}

pub struct McapLog {
    path: String,
    channels: Channels,
    writer: Option<McapWriterHandle<BufWriter<File>>>,
}

impl McapLog {
    pub fn create(path: &Path, topics: &[Topic]) -> Result<McapLog, LogError> {
        let p = path.display().to_string();
        let channels = Channels::new(topics).map_err(|e| LogError::Io(p.clone(), e))?;
        let options = McapWriteOptions::new().compression(None).profile("");
        let writer = McapWriter::with_options(options)
            .context(&channels.context)
            .create_new_buffered_file(path)
            .map_err(|e| LogError::Io(p.clone(), e.to_string()))?;
        Ok(McapLog {
            path: p,
            channels,
            writer: Some(writer),
        })
    }

    pub fn write(&self, frames: &[Frame]) {
        for f in frames {
            self.channels.log(f);
        }
    }

    /// Push what is buffered to the file: the SDK reports a failed write only here (and at
    /// [`McapLog::finish`]), not per message.
    pub fn flush(&self) -> Result<(), LogError> {
        match &self.writer {
            Some(w) => w
                .flush()
                .map_err(|e| LogError::Io(self.path.clone(), e.to_string())),
            None => Ok(()),
        }
    }

    pub fn finish(&mut self) -> Result<(), LogError> {
        if let Some(w) = self.writer.take() {
            w.close()
                .map_err(|e| LogError::Io(self.path.clone(), e.to_string()))?;
        }
        Ok(())
    }
}

fn finite(at: &str, what: &str, xs: &[f64]) -> Result<(), String> {
    match xs.iter().find(|x| !x.is_finite()) {
        Some(x) => Err(format!("{at}: {what} is {x}")),
        None => Ok(()),
    }
}

fn check_pose(at: &str, p: Option<&foxglove::messages::Pose>) -> Result<(), String> {
    let p = p.ok_or_else(|| format!("{at}: no pose"))?;
    let v = p.position.as_ref().ok_or(format!("{at}: no position"))?;
    let q = p
        .orientation
        .as_ref()
        .ok_or(format!("{at}: no orientation"))?;
    finite(at, "position", &[v.x, v.y, v.z])?;
    let norm = (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt();
    if (norm - 1.0).abs() > 1e-6 {
        return Err(format!(
            "{at}: orientation is not a unit quaternion (|q| = {norm})"
        ));
    }
    Ok(())
}

fn check_frame(at: &str, frame_id: &str) -> Result<(), String> {
    if frame_id != "world" {
        return Err(format!("{at}: frame_id {frame_id:?}, expected \"world\""));
    }
    Ok(())
}

fn decode<T: Decode>(at: &str, data: &[u8]) -> Result<T, String>
where
    T::Error: std::fmt::Display,
{
    T::decode(data).map_err(|e| format!("{at}: {e}"))
}

/// Decode one message of a Foxglove well-known schema and check what the viewer relies on.
fn check_sdk_message(at: &str, schema: &str, data: &[u8]) -> Result<(), String> {
    match schema {
        "foxglove.SceneUpdate" => {
            let m: SceneUpdate = decode(at, data)?;
            if m.entities.is_empty() {
                return Err(format!("{at}: no entities"));
            }
            for e in &m.entities {
                check_frame(at, &e.frame_id)?;
                if e.id.is_empty() {
                    return Err(format!("{at}: an entity without id"));
                }
                for s in &e.spheres {
                    check_pose(at, s.pose.as_ref())?;
                }
                for l in &e.lines {
                    if l.points.len() < 2 {
                        return Err(format!("{at}: line of {} point(s)", l.points.len()));
                    }
                    for p in &l.points {
                        finite(at, "line point", &[p.x, p.y, p.z])?;
                    }
                }
            }
        }
        "foxglove.PoseInFrame" => {
            let m: PoseInFrame = decode(at, data)?;
            check_frame(at, &m.frame_id)?;
            check_pose(at, m.pose.as_ref())?;
        }
        "foxglove.PosesInFrame" => {
            let m: PosesInFrame = decode(at, data)?;
            check_frame(at, &m.frame_id)?;
            for p in &m.poses {
                check_pose(at, Some(p))?;
            }
        }
        "foxglove.Log" => {
            let m: Log = decode(at, data)?;
            if m.name.is_empty() || m.message.is_empty() || !(1..=5).contains(&m.level) {
                return Err(format!("{at}: log without name, message or level ({m:?})"));
            }
        }
        other => return Err(format!("{at}: unknown protobuf schema {other}")),
    }
    Ok(())
}

/// What `check-log` found on one channel.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ChannelCheck {
    pub messages: u64,
    /// Schema name and message encoding.
    pub schema: String,
    pub encoding: String,
}

/// Read an MCAP file back and check every message: Foxglove's messages decoded with the SDK's
/// types, the stack's JSON ones against their JSON schema. What each topic holds, or the first
/// problem.
pub fn check(path: &Path) -> Result<BTreeMap<String, ChannelCheck>, String> {
    let shown = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| format!("{shown}: {e}"))?;
    let stream = mcap::MessageStream::new(&bytes).map_err(|e| format!("{shown}: {e}"))?;
    let mut counts = BTreeMap::new();
    for m in stream {
        let m = m.map_err(|e| format!("{shown}: {e}"))?;
        let ch = &m.channel;
        let at = format!("{} #{}", ch.topic, m.sequence);
        let schema = ch
            .schema
            .as_ref()
            .ok_or_else(|| format!("{shown}: channel {} has no schema", ch.topic))?;
        match (schema.encoding.as_str(), ch.message_encoding.as_str()) {
            ("protobuf", "protobuf") => check_sdk_message(&at, &schema.name, &m.data)?,
            ("jsonschema", "json") => {
                let s: Value = serde_json::from_slice(&schema.data)
                    .map_err(|e| format!("schema {}: {e}", schema.name))?;
                let v: Value = serde_json::from_slice(&m.data).map_err(|e| format!("{at}: {e}"))?;
                validate(&s, &v, &at)?;
            }
            (s, e) => {
                return Err(format!(
                    "{shown}: channel {} has schema encoding {s:?} and message encoding {e:?}",
                    ch.topic
                ));
            }
        }
        let c = counts
            .entry(ch.topic.clone())
            .or_insert_with(|| ChannelCheck {
                messages: 0,
                schema: schema.name.clone(),
                encoding: ch.message_encoding.clone(),
            });
        c.messages += 1;
    }
    Ok(counts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observe::scene::Scene;
    use shared_types::messages::StateSample;

    #[test]
    fn a_written_log_reads_back_with_the_well_known_schemas() {
        let m = shared_types::Mission::paper().unwrap();
        let sc = shared_types::Scenario::generate(&m).unwrap();
        let path = std::env::temp_dir().join(format!("auv-mcap-{}.mcap", std::process::id()));
        let mut log = McapLog::create(&path, &Topic::MISSION).unwrap();
        let mut scene = Scene::new();
        log.write(&scene.graph(&sc).unwrap());
        let mut v = StateSample::default();
        for t in 0..10 {
            v.sim_time_s = f64::from(t);
            log.write(&scene.state(&v).unwrap());
        }
        log.write(&scene.log("launcher", "warning: a test line").unwrap());
        log.finish().unwrap();
        let counts = check(&path).unwrap();
        assert_eq!(counts["/scene/graph"].messages, 1);
        assert_eq!(counts["/vehicle/pose"].messages, 5, "every 2 s of 10 s");
        assert_eq!(counts["/log"].messages, 1);
        assert_eq!(counts["/vehicle_state"].schema, "auv.VehicleState");
        assert_eq!(counts["/vehicle_state"].encoding, "json");
        let bytes = std::fs::read(&path).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let names: std::collections::BTreeSet<String> =
            summary.schemas.values().map(|s| s.name.clone()).collect();
        for n in [
            "foxglove.SceneUpdate",
            "foxglove.PoseInFrame",
            "foxglove.Log",
        ] {
            assert!(names.contains(n), "{n} missing from {names:?}");
        }
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn a_corrupt_scene_message_is_named() {
        let e =
            check_sdk_message("/scene/path #3", "foxglove.SceneUpdate", &[0x0a, 0xff]).unwrap_err();
        assert!(e.starts_with("/scene/path #3"), "{e}");
        let mut scene = Scene::new();
        let mut v = StateSample::default();
        v.position[0] = f64::NAN;
        let f = scene.state(&v).unwrap();
        let pose = f.iter().find(|f| f.topic == Topic::Pose).unwrap();
        let e =
            check_sdk_message("/vehicle/pose #1", "foxglove.PoseInFrame", &pose.data).unwrap_err();
        assert!(e.contains("position is NaN"), "{e}");
    }
}
