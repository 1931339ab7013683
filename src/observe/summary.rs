//! A batch of missions summarised: one row per run (from its `report.json`), the aggregate
//! figures of `summary.json`, and `summary.md`.

use serde::{Deserialize, Serialize};

use super::stats::{mean, percentile};

/// One mission of the batch, as summarised.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunRow {
    pub seed: u64,
    pub exit_code: Option<i32>,
    pub success: bool,
    pub status: String,
    pub collisions: u32,
    pub total_weight: f64,
    /// The exact solver's optimum for the mission's initial plan (same expected times).
    pub initial_optimum: f64,
    pub mission_time_s: f64,
    pub t_available_s: f64,
    pub t_remaining_s: f64,
    pub replans: u32,
    pub route_calls: usize,
    pub path_calls: usize,
    /// Path calls whose plan starts with a loiter (a hold or a helix; flown or not).
    pub loiter_plans: usize,
    pub restarts: u32,
    pub wall_s: f64,
    /// Mean route-planner cost over the mission's calls (paper Fig. 11).
    pub mean_route_cost: f64,
    pub final_route_cost: f64,
    /// Moving-obstacle prediction: (obstacle, sonar period) pairs, inside the bound, within 3σ.
    pub prediction: [u64; 3],
    /// CPU of each route and path call (for the percentiles; `batch merge` recomputes them).
    #[serde(default)]
    pub route_cpu_ms: Vec<f64>,
    #[serde(default)]
    pub path_cpu_ms: Vec<f64>,
    /// The run's re-plan reactions (`report.json` → `latency.replan_reaction`): how many, their
    /// p50 and the slowest, wall ms (0 when the mission did not re-plan).
    #[serde(default)]
    pub replan_reactions: u64,
    #[serde(default)]
    pub replan_reaction_ms_p50: f64,
    #[serde(default)]
    pub replan_reaction_ms_max: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Summary {
    /// BLAKE3 of the mission with its seed cleared: `batch merge` joins only shards of one
    /// mission.
    #[serde(default)]
    pub mission_digest: String,
    pub runs: usize,
    pub succeeded: usize,
    pub success_rate: f64,
    pub collisions: u32,
    pub failed_seeds: Vec<u64>,
    pub mean_mission_time_ratio: f64,
    pub mean_t_remaining_ratio: f64,
    pub max_t_remaining_ratio: f64,
    pub mean_total_weight: f64,
    pub mean_weight_ratio_to_initial_optimum: f64,
    pub min_weight_ratio_to_initial_optimum: f64,
    pub mean_replans: f64,
    pub route_cpu_ms_p50: f64,
    pub route_cpu_ms_p99: f64,
    pub path_cpu_ms_p50: f64,
    pub path_cpu_ms_p99: f64,
    /// Missions with at least one loiter plan.
    pub missions_with_loiter_plans: usize,
    /// Over every (moving obstacle, sonar period) of every mission: the fraction whose truth
    /// lay inside the bound the path planner plans against (target ≥ 0.997).
    pub prediction_coverage: f64,
    /// The same for the centre within 3σ per horizontal axis (the model's calibration;
    /// 0.9973² ≈ 0.995 if the spread is what the planner predicts).
    pub prediction_sigma_coverage: f64,
    /// Missions that re-planned, and over them: the median and the 90th percentile of each
    /// mission's p50 re-plan reaction, and the slowest reaction of all (wall ms; with
    /// `--jobs` > 1 missions share the cores, so this is a loaded host).
    #[serde(default)]
    pub replan_reaction_missions: usize,
    #[serde(default)]
    pub replan_reaction_ms_p50: f64,
    #[serde(default)]
    pub replan_reaction_ms_p90: f64,
    #[serde(default)]
    pub replan_reaction_ms_max: f64,
    pub restarts: u32,
    pub wall_s: f64,
    pub per_run: Vec<RunRow>,
}

/// Σ numerators / Σ denominators (1 when there is nothing to count).
fn ratio(parts: impl Iterator<Item = (u64, u64)>) -> f64 {
    let (n, d) = parts.fold((0u64, 0u64), |(n, d), (a, b)| (n + a, d + b));
    if d == 0 { 1.0 } else { n as f64 / d as f64 }
}

impl Summary {
    /// The aggregate over `rows` (sorted by seed), which took `wall_s` to produce.
    pub fn from_rows(mission_digest: String, rows: Vec<RunRow>, wall_s: f64) -> Summary {
        let ratios: Vec<f64> = rows
            .iter()
            .map(|r| {
                if r.initial_optimum > 0.0 {
                    r.total_weight / r.initial_optimum
                } else {
                    1.0
                }
            })
            .collect();
        let rem: Vec<f64> = rows
            .iter()
            .map(|r| r.t_remaining_s / r.t_available_s.max(1e-9))
            .collect();
        let route_cpu: Vec<f64> = rows.iter().flat_map(|r| r.route_cpu_ms.clone()).collect();
        let path_cpu: Vec<f64> = rows.iter().flat_map(|r| r.path_cpu_ms.clone()).collect();
        let succeeded = rows.iter().filter(|r| r.success).count();
        let reacted: Vec<&RunRow> = rows.iter().filter(|r| r.replan_reactions > 0).collect();
        let reaction_p50s: Vec<f64> = reacted.iter().map(|r| r.replan_reaction_ms_p50).collect();
        Summary {
            mission_digest,
            runs: rows.len(),
            succeeded,
            success_rate: succeeded as f64 / rows.len().max(1) as f64,
            collisions: rows.iter().map(|r| r.collisions).sum(),
            failed_seeds: rows.iter().filter(|r| !r.success).map(|r| r.seed).collect(),
            mean_mission_time_ratio: mean(
                &rows
                    .iter()
                    .map(|r| r.mission_time_s / r.t_available_s.max(1e-9))
                    .collect::<Vec<_>>(),
            ),
            mean_t_remaining_ratio: mean(&rem),
            max_t_remaining_ratio: rem.iter().copied().fold(0.0, f64::max),
            mean_total_weight: mean(&rows.iter().map(|r| r.total_weight).collect::<Vec<_>>()),
            mean_weight_ratio_to_initial_optimum: mean(&ratios),
            min_weight_ratio_to_initial_optimum: ratios
                .iter()
                .copied()
                .fold(f64::INFINITY, f64::min),
            mean_replans: mean(
                &rows
                    .iter()
                    .map(|r| f64::from(r.replans))
                    .collect::<Vec<_>>(),
            ),
            route_cpu_ms_p50: percentile(&route_cpu, 0.5),
            route_cpu_ms_p99: percentile(&route_cpu, 0.99),
            path_cpu_ms_p50: percentile(&path_cpu, 0.5),
            path_cpu_ms_p99: percentile(&path_cpu, 0.99),
            missions_with_loiter_plans: rows.iter().filter(|r| r.loiter_plans > 0).count(),
            prediction_coverage: ratio(rows.iter().map(|r| (r.prediction[1], r.prediction[0]))),
            prediction_sigma_coverage: ratio(
                rows.iter().map(|r| (r.prediction[2], r.prediction[0])),
            ),
            replan_reaction_missions: reacted.len(),
            replan_reaction_ms_p50: percentile(&reaction_p50s, 0.5),
            replan_reaction_ms_p90: percentile(&reaction_p50s, 0.9),
            replan_reaction_ms_max: reacted
                .iter()
                .map(|r| r.replan_reaction_ms_max)
                .fold(0.0, f64::max),
            restarts: rows.iter().map(|r| r.restarts).sum(),
            wall_s,
            per_run: rows,
        }
    }

    /// `summary.md`: the headline and a table of every run.
    pub fn markdown(&self) -> String {
        let s = self;
        let mut m = String::from("# Batch summary\n\n");
        m.push_str(&s.headline());
        m.push_str("\n\n| seed | status | collisions | weight | optimum (initial plan) | mission time s | T_remaining s | re-plans | route calls | path calls | loiter plans | restarts |\n|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
        for r in &s.per_run {
            m.push_str(&format!(
                "| {} | {} | {} | {} | {} | {:.1} | {:.1} | {} | {} | {} | {} | {} |\n",
                r.seed,
                r.status,
                r.collisions,
                r.total_weight,
                r.initial_optimum,
                r.mission_time_s,
                r.t_remaining_s,
                r.replans,
                r.route_calls,
                r.path_calls,
                r.loiter_plans,
                r.restarts
            ));
        }
        m
    }

    /// One paragraph with the batch's figures.
    pub fn headline(&self) -> String {
        let s = self;
        format!(
            "{} missions: {} succeeded ({:.1} %), {} collisions; mission time / T_available {:.3} (T_remaining {:.1} % on average, at most {:.1} %); total weight {:.2} on average, {:.3} of the initial plan's optimum (worst {:.3}); {:.2} re-plans per mission; re-plan reaction p50 {:.1} ms (median over the {} missions that re-planned; p90 {:.1} ms, slowest {:.1} ms); route-planner CPU p50 {:.2} ms / p99 {:.2} ms, path-planner CPU p50 {:.2} ms / p99 {:.2} ms; {} missions planned a loiter; moving-obstacle prediction covered the truth in {:.4} of {} (obstacle, sonar period) pairs (centre within 3 sigma: {:.4}); {} restarts; {:.0} s wall",
            s.runs,
            s.succeeded,
            100.0 * s.success_rate,
            s.collisions,
            s.mean_mission_time_ratio,
            100.0 * s.mean_t_remaining_ratio,
            100.0 * s.max_t_remaining_ratio,
            s.mean_total_weight,
            s.mean_weight_ratio_to_initial_optimum,
            s.min_weight_ratio_to_initial_optimum,
            s.mean_replans,
            s.replan_reaction_ms_p50,
            s.replan_reaction_missions,
            s.replan_reaction_ms_p90,
            s.replan_reaction_ms_max,
            s.route_cpu_ms_p50,
            s.route_cpu_ms_p99,
            s.path_cpu_ms_p50,
            s.path_cpu_ms_p99,
            s.missions_with_loiter_plans,
            s.prediction_coverage,
            s.per_run.iter().map(|r| r.prediction[0]).sum::<u64>(),
            s.prediction_sigma_coverage,
            s.restarts,
            s.wall_s
        )
    }
}
