//! Where the launcher's view of the mission goes: the [`Scene`] frames to `mission.mcap` and
//! to the live viewers, each optional; and the roles' log files, followed as they grow, onto
//! the `/log` channel.

use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use serde_json::Value;
use shared_types::Scenario;
use shared_types::messages::{LocalPath, MissionProgress, ObstacleSnapshot, Route, StateSample};

use super::live::{Live, LiveSummary};
use super::mcap_log::{LogError, McapLog};
use super::scene::{EncodeError, Frame, Scene, Topic};

/// How often the roles' log files are looked at.
const LOG_POLL: Duration = Duration::from_millis(250);

/// A role's log file, read from where the last look stopped.
struct Tail {
    name: String,
    path: PathBuf,
    offset: u64,
    partial: String,
}

impl Tail {
    /// Complete lines appended since the last call.
    fn new_lines(&mut self) -> Vec<String> {
        let Ok(mut f) = std::fs::File::open(&self.path) else {
            return Vec::new();
        };
        let mut buf = Vec::new();
        if f.seek(SeekFrom::Start(self.offset)).is_err() || f.read_to_end(&mut buf).is_err() {
            return Vec::new();
        }
        self.offset += buf.len() as u64;
        self.partial.push_str(&String::from_utf8_lossy(&buf));
        let Some(end) = self.partial.rfind('\n') else {
            return Vec::new();
        };
        let rest = self.partial.split_off(end + 1);
        let lines = std::mem::replace(&mut self.partial, rest);
        lines
            .lines()
            .filter(|l| !l.trim().is_empty())
            .map(str::to_string)
            .collect()
    }
}

pub struct MissionView {
    scene: Scene,
    mcap: Option<McapLog>,
    live: Option<Live>,
    tails: Vec<Tail>,
    last_poll: Instant,
}

impl MissionView {
    /// `mcap`: the file to write (none with `--no-mcap`); `live`: a started server;
    /// `role_logs`: (name, file) of every role log to follow.
    pub fn new(
        scenario: &Scenario,
        mcap: Option<&Path>,
        live: Option<Live>,
        role_logs: Vec<(String, PathBuf)>,
    ) -> Result<MissionView, LogError> {
        let mcap = (mcap.map(|p| McapLog::create(p, &Topic::MISSION))).transpose()?;
        let mut view = MissionView {
            scene: Scene::new(),
            mcap,
            live,
            tails: role_logs
                .into_iter()
                .map(|(name, path)| Tail {
                    name,
                    path,
                    offset: 0,
                    partial: String::new(),
                })
                .collect(),
            last_poll: Instant::now(),
        };
        let graph = view.scene.graph(scenario);
        view.emit(graph)?;
        Ok(view)
    }

    fn emit(&mut self, frames: Result<Vec<Frame>, EncodeError>) -> Result<(), LogError> {
        let frames = frames?;
        if let Some(m) = &self.mcap {
            m.write(&frames);
        }
        if let Some(l) = &self.live {
            l.push(&frames);
        }
        Ok(())
    }

    pub fn route(&mut self, r: &Route, s: &Scenario) -> Result<(), LogError> {
        let f = self.scene.route(r, s);
        self.emit(f)
    }

    pub fn path(&mut self, p: &LocalPath) -> Result<(), LogError> {
        let f = self.scene.path(p);
        self.emit(f)
    }

    /// Whether [`MissionView::state`] would show a state of simulation time `t`.
    pub fn wants_state(&self, t: f64) -> bool {
        self.scene.wants_state(t)
    }

    /// Whether [`MissionView::snapshot`] would show a snapshot of simulation time `t`.
    pub fn wants_snapshot(&self, t: f64) -> bool {
        self.scene.wants_snapshot(t)
    }

    pub fn state(&mut self, v: &StateSample) -> Result<(), LogError> {
        let f = self.scene.state(v);
        self.emit(f)
    }

    pub fn snapshot(&mut self, s: &ObstacleSnapshot) -> Result<(), LogError> {
        let f = self.scene.snapshot(s);
        self.emit(f)
    }

    /// A waypoint reached: also the moment the file is flushed, so a failing disk is found
    /// within a waypoint.
    pub fn progress(&mut self, p: &MissionProgress) -> Result<(), LogError> {
        let f = self.scene.progress(p);
        self.emit(f)?;
        self.mcap.as_ref().map_or(Ok(()), McapLog::flush)
    }

    pub fn fault(&mut self, f: &Value) -> Result<(), LogError> {
        let frames = self.scene.fault(f);
        self.emit(frames)
    }

    /// A line the launcher printed (or would have, with `--quiet`).
    pub fn launcher_line(&mut self, line: &str) -> Result<(), LogError> {
        let f = self.scene.log("launcher", line);
        self.emit(f)
    }

    /// New lines in the roles' log files, at most every [`LOG_POLL`] unless `now`.
    pub fn follow_role_logs(&mut self, now: bool) -> Result<(), LogError> {
        if !now && self.last_poll.elapsed() < LOG_POLL {
            return Ok(());
        }
        self.last_poll = Instant::now();
        let mut lines = Vec::new();
        for t in &mut self.tails {
            lines.extend(t.new_lines().into_iter().map(|l| (t.name.clone(), l)));
        }
        for (name, line) in lines {
            let f = self.scene.log(&name, &line);
            self.emit(f)?;
        }
        Ok(())
    }

    /// Close the file and stop the live view (after sending what is queued).
    pub fn finish(&mut self) -> Result<Option<LiveSummary>, LogError> {
        self.follow_role_logs(true)?;
        let live = self.live.take().map(Live::finish);
        if let Some(m) = &mut self.mcap {
            m.finish()?;
        }
        Ok(live)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tail_returns_each_complete_line_once() {
        let path = std::env::temp_dir().join(format!("auv-tail-{}.log", std::process::id()));
        std::fs::write(&path, "one\ntw").unwrap();
        let mut t = Tail {
            name: "r".into(),
            path: path.clone(),
            offset: 0,
            partial: String::new(),
        };
        assert_eq!(t.new_lines(), vec!["one"]);
        assert!(t.new_lines().is_empty());
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .unwrap();
        std::io::Write::write_all(&mut f, b"o\n\nthree\n").unwrap();
        assert_eq!(t.new_lines(), vec!["two", "three"]);
        let _ = std::fs::remove_file(&path);
    }
}
