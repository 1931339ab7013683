//! Command-line interface: subcommands and their dispatch.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};
use shared_types::mission::RouteSolver;
use shared_types::{Mission, Scenario};

use crate::exit::{CmdResult, Failure, SUCCESS};

#[derive(Debug, Parser)]
#[command(
    name = "auv-stack",
    version,
    about = "Onboard AUV task assignment (route planner) and motion planning (path planner) over iceoryx2"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

/// Which mission and seed a command works on.
#[derive(Debug, Args, Clone)]
pub struct MissionArgs {
    /// Mission file (TOML); the embedded paper mission when omitted.
    #[arg(long, value_name = "FILE")]
    pub mission: Option<PathBuf>,
    /// Override `simulation.seed`.
    #[arg(long)]
    pub seed: Option<u64>,
}

impl MissionArgs {
    pub fn load(&self) -> Result<Mission, Failure> {
        Ok(Mission::load(self.mission.as_deref())?.with_seed(self.seed))
    }
    pub fn load_scenario(&self) -> Result<(Mission, Scenario), Failure> {
        let mission = self.load()?;
        let scenario = Scenario::generate(&mission)?;
        Ok((mission, scenario))
    }
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Many missions over a seed range, J at a time; summary.json, summary.md and figures.
    Batch(crate::batch::BatchArgs),
    /// Write a run directory's plots (SVG and PNG): map, depth, path calls, time budget.
    Plot {
        /// The run directory.
        run_dir: PathBuf,
    },
    /// Read a run's mission.mcap back and check every message against its schema.
    CheckLog {
        /// The MCAP file (or a run directory holding mission.mcap).
        path: PathBuf,
    },
    /// Show the embedded default mission (the paper's scenario).
    Mission {
        /// Print the mission file to stdout.
        #[arg(long)]
        print: bool,
    },
    /// Check a mission file: exit 0 when valid, 2 with the field and line otherwise.
    Validate {
        /// Mission file; the embedded default when omitted.
        file: Option<PathBuf>,
        /// Override `simulation.seed` for the scenario-level checks.
        #[arg(long)]
        seed: Option<u64>,
    },
    /// Run a full mission: start the three processes, supervise them, report (Table 1).
    Run(crate::launcher::RunArgs),
    /// The outer layer's process (started by `run`, or by hand).
    RoutePlanner(crate::roles::RoleArgs),
    /// The inner layer's process (started by `run`, or by hand).
    PathPlanner(crate::roles::RoleArgs),
    /// The vehicle and ocean emulator's process (started by `run`, or by hand).
    VehicleEmulator(crate::roles::RoleArgs),
    /// Plan one route with the outer layer (PSO or the exact solver).
    PlanRoute {
        #[command(flatten)]
        mission: MissionArgs,
        /// Solver; the mission's `route_planner.solver` when omitted.
        #[arg(long, value_enum)]
        solver: Option<SolverArg>,
        /// Start waypoint (re-planning from WP); the mission's start when omitted.
        #[arg(long, value_name = "WP")]
        from: Option<u32>,
        /// Time budget in seconds; the mission's T_available when omitted.
        #[arg(long, value_name = "S")]
        t_available: Option<f64>,
        #[arg(long)]
        json: bool,
    },
    /// Plan one local path with the inner layer for an edge, against its a-priori obstacles.
    PlanPath {
        #[command(flatten)]
        mission: MissionArgs,
        /// Edge start waypoint; the mission's start when omitted.
        #[arg(long, value_name = "WP")]
        from: Option<u32>,
        /// Edge end waypoint; the mission's destination when omitted.
        #[arg(long, value_name = "WP")]
        to: Option<u32>,
        #[arg(long)]
        json: bool,
    },
    /// The peer process of `bench ipc` (started by it).
    #[command(hide = true)]
    BenchIpcPeer(crate::bench_ipc::PeerArgs),
    /// Benchmarks (use --release).
    Bench {
        #[command(subcommand)]
        what: BenchCommand,
    },
    /// Generate the scenario (waypoints, edges, tasks) of a mission and seed.
    Scenario {
        #[command(flatten)]
        mission: MissionArgs,
        /// Print as JSON.
        #[arg(long)]
        json: bool,
        /// Include each edge's a-priori obstacles (JSON only).
        #[arg(long)]
        obstacles: bool,
    },
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum SolverArg {
    Pso,
    Exact,
}

impl From<SolverArg> for RouteSolver {
    fn from(s: SolverArg) -> RouteSolver {
        match s {
            SolverArg::Pso => RouteSolver::Pso,
            SolverArg::Exact => RouteSolver::Exact,
        }
    }
}

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Path planner over many random edges with their generated obstacles.
    /// (`--seed S`: the first scenario seed, default 1; 50 edges per scenario.)
    Path {
        #[command(flatten)]
        mission: MissionArgs,
        /// Number of edges.
        #[arg(long, default_value_t = 1000)]
        edges: usize,
        #[arg(long)]
        json: bool,
    },
    /// IPC latency between two processes: iceoryx2 (the stack's wait strategies) vs a Unix
    /// domain socket with serde.
    Ipc(crate::bench_ipc::IpcArgs),
    /// The emulator alone: simulated seconds per wall second, wall time per step.
    Emulator {
        #[command(flatten)]
        mission: MissionArgs,
        /// Vehicle model: kinematic | remus100.
        #[arg(long, default_value = "kinematic")]
        model: String,
        /// Simulated seconds (the paper mission's length by default).
        #[arg(long, default_value_t = 9000.0)]
        sim_s: f64,
        #[arg(long)]
        json: bool,
    },
    /// PSO vs exact route planner over many seeds.
    Route {
        #[command(flatten)]
        mission: MissionArgs,
        /// Inclusive seed range A..B.
        #[arg(long, default_value = "1..100")]
        seeds: String,
        #[arg(long)]
        json: bool,
    },
}

pub fn dispatch(cli: Cli) -> CmdResult {
    use shared_types::messages::Role;
    match cli.command {
        Command::Run(args) => crate::launcher::run(&args),
        Command::Batch(args) => crate::batch::batch(&args),
        Command::Plot { run_dir } => {
            let written = crate::plots::run_plots(&run_dir).map_err(Failure::bad_input)?;
            println!(
                "wrote {} (SVG and PNG) in {}",
                written.join(", "),
                run_dir.display()
            );
            Ok(SUCCESS)
        }
        Command::CheckLog { path } => {
            let file = if path.is_dir() {
                path.join("mission.mcap")
            } else {
                path
            };
            let counts = crate::mcap_log::check(&file)
                .map_err(|e| Failure::bad_input(anyhow::anyhow!(e)))?;
            let total: u64 = counts.values().sum();
            for (topic, n) in &counts {
                println!("{topic:<20} {n:>7} messages");
            }
            println!(
                "{}: {total} messages, all valid against their schemas",
                file.display()
            );
            Ok(SUCCESS)
        }
        Command::RoutePlanner(args) => crate::roles::run_role(Role::RoutePlanner, &args),
        Command::PathPlanner(args) => crate::roles::run_role(Role::PathPlanner, &args),
        Command::VehicleEmulator(args) => crate::roles::run_role(Role::VehicleEmulator, &args),
        Command::PlanRoute {
            mission,
            solver,
            from,
            t_available,
            json,
        } => crate::plan::plan_route(&mission, solver.map(Into::into), from, t_available, json),
        Command::PlanPath {
            mission,
            from,
            to,
            json,
        } => crate::plan::plan_path(&mission, from, to, json),
        Command::BenchIpcPeer(args) => crate::bench_ipc::peer(&args),
        Command::Bench { what } => match what {
            BenchCommand::Ipc(args) => crate::bench_ipc::bench_ipc(&args),
            BenchCommand::Emulator {
                mission,
                model,
                sim_s,
                json,
            } => crate::bench::bench_emulator(&mission, &model, sim_s, json),
            BenchCommand::Path {
                mission,
                edges,
                json,
            } => {
                let seed = mission.seed.unwrap_or(1);
                crate::bench::bench_path(&mission, edges, seed, json)
            }
            BenchCommand::Route {
                mission,
                seeds,
                json,
            } => {
                let range = crate::bench::parse_seed_range(&seeds)
                    .map_err(|e| Failure::bad_input(anyhow::anyhow!("--seeds: {e}")))?;
                crate::bench::bench_route(&mission, range, json)
            }
        },
        Command::Mission { print } => {
            if print {
                print!("{}", shared_types::mission::PAPER_MISSION_TOML);
            } else {
                let m = Mission::paper()?;
                println!(
                    "embedded mission {:?}: {} waypoints, start {} -> destination {}, T_available {} s (use --print for the file)",
                    m.name,
                    m.graph.waypoints,
                    m.graph.start,
                    m.graph.destination,
                    m.budget.t_available_s
                );
            }
            Ok(SUCCESS)
        }
        Command::Validate { file, seed } => {
            let args = MissionArgs {
                mission: file.clone(),
                seed,
            };
            let (mission, scenario) = args.load_scenario()?;
            println!(
                "{}: valid ({} waypoints, {} edges, {} tasks, seed {})",
                file.as_ref()
                    .map_or("<embedded missions/paper.toml>".to_string(), |p| p
                        .display()
                        .to_string()),
                scenario.waypoints.len(),
                scenario.edges.len(),
                scenario.tasks.len(),
                mission.simulation.seed
            );
            Ok(SUCCESS)
        }
        Command::Scenario {
            mission,
            json,
            obstacles,
        } => {
            let (m, s) = mission.load_scenario()?;
            if json {
                let mut v = s.to_json();
                if obstacles {
                    let per_edge: Vec<serde_json::Value> = s
                        .edges
                        .iter()
                        .map(|e| {
                            serde_json::json!({
                                "from": e.from,
                                "to": e.to,
                                "obstacles": s.edge_obstacles(&m, e.from, e.to),
                            })
                        })
                        .collect();
                    v["edge_obstacles"] = serde_json::Value::Array(per_edge);
                }
                crate::exit::print_json(&v)?;
            } else {
                print_scenario(&s);
            }
            Ok(SUCCESS)
        }
    }
}

fn print_scenario(s: &Scenario) {
    println!(
        "scenario {:?} seed {}: {} waypoints, {} edges, start {} -> destination {}, T_available {} s, V {} m/s",
        s.name,
        s.seed,
        s.waypoints.len(),
        s.edges.len(),
        s.start,
        s.destination,
        s.t_available_s,
        s.speed_mps
    );
    println!("tasks:");
    for t in &s.tasks {
        let e = s.edge(t.from, t.to);
        println!(
            "  {:>2}-{:<2} weight {:>4}  length {:>7.1} m  time {:>6.1} s",
            t.from,
            t.to,
            t.weight,
            e.map_or(f64::NAN, |e| e.length_m),
            e.map_or(f64::NAN, |e| e.time_s)
        );
    }
}
