//! A fleet's task allocation: the team orienteering problem over the mission's task edges.
//!
//! Several vehicles, each with its own start, destination and time budget, share one
//! mission's tasks: every task is collected by at most one vehicle, every vehicle's route
//! is a route of the single-vehicle problem (simple, within its own budget), and the team's
//! total weight is to be as large as possible. The allocation is a block-coordinate search
//! over the vehicles with the single-vehicle tour search ([`crate::task_tour::solve`]) as
//! the block solver:
//!
//! 1. vehicles in turn (the largest budget first) take the best route over the tasks no one
//!    holds yet;
//! 2. rounds: each vehicle re-plans over its own tasks plus the free ones (kept only if it
//!    then collects more), and each pair re-plans over both their tasks plus the free ones,
//!    the first taking the best route, the second the best over what is left (kept only if
//!    the pair's total grows) — so tasks move between vehicles and swap;
//! 3. until a round changes nothing, or [`TeamLimits::rounds`].
//!
//! Every candidate is scored on the same shortest-time task graph ([`TaskMetric`], built
//! once for every vehicle's ends), so the search is deterministic for a seed. The bound is
//! the sum of the vehicles' single-vehicle knapsack bounds ([`crate::bound`]), each over
//! all tasks: no vehicle collects more than that alone. Not in the paper (one vehicle).

use shared_types::rng::Rng;

use crate::bound::knapsack_bound;
use crate::decode::Decoded;
use crate::graph::{RouteGraph, Wp};
use crate::task_tour::{TaskMetric, TourLimits, solve};

/// One vehicle of the fleet: where its route starts and ends, and its time budget.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TeamVehicle {
    pub start: Wp,
    pub dest: Wp,
    pub t_available: f64,
}

/// Settings of [`allocate`].
#[derive(Debug, Clone, Copy)]
pub struct TeamLimits {
    /// The tour search of each block.
    pub tour: TourLimits,
    /// Improvement rounds at most.
    pub rounds: u32,
}

/// The fleet's plan: one route per vehicle (`None`: not even its way home fits) and who
/// collects each task of [`RouteGraph::tasks`] (in that order).
#[derive(Debug, Clone, PartialEq)]
pub struct TeamPlan {
    pub routes: Vec<Option<Decoded>>,
    pub owner: Vec<Option<usize>>,
    pub weight: f64,
    /// No allocation collects more.
    pub upper_bound: f64,
}

/// Allocate `g`'s tasks among `vehicles` (module docs).
pub fn allocate(
    g: &RouteGraph,
    vehicles: &[TeamVehicle],
    limits: TeamLimits,
    rng: &mut Rng,
) -> TeamPlan {
    let tasks = g.tasks();
    let mut keys: Vec<Wp> = vehicles.iter().flat_map(|v| [v.start, v.dest]).collect();
    keys.extend(tasks.iter().flat_map(|&(a, b, _)| [a, b]));
    keys.sort_unstable();
    keys.dedup();
    let metric = TaskMetric::new(g, &keys);
    let search = Search {
        g,
        metric: &metric,
        tasks: &tasks,
        vehicles,
        limits: limits.tour,
    };
    let mut plan = Allocation {
        routes: vec![None; vehicles.len()],
        owner: vec![None; tasks.len()],
    };
    let mut order: Vec<usize> = (0..vehicles.len()).collect();
    order.sort_by(|&a, &b| {
        vehicles[b]
            .t_available
            .total_cmp(&vehicles[a].t_available)
            .then(a.cmp(&b))
    });
    for &k in &order {
        let block = search.best_over(k, &plan.owner, &[k], rng);
        plan.assign(k, block);
    }
    for _ in 0..limits.rounds {
        let mut changed = false;
        for k in 0..vehicles.len() {
            let block = search.best_over(k, &plan.owner, &[k], rng);
            if weight_of(&block.0) > weight_of(&plan.routes[k]) + 1e-9 {
                plan.assign(k, block);
                changed = true;
            }
        }
        for i in 0..vehicles.len() {
            for j in 0..vehicles.len() {
                if i != j && search.improve_pair(&mut plan, i, j, rng) {
                    changed = true;
                }
            }
        }
        if !changed {
            break;
        }
    }
    let upper_bound = vehicles
        .iter()
        .map(|v| knapsack_bound(g, &metric, v.start, v.dest, v.t_available))
        .sum::<f64>()
        .min(tasks.iter().map(|t| t.2).sum());
    let weight = plan.routes.iter().map(weight_of).sum();
    TeamPlan {
        routes: plan.routes,
        owner: plan.owner,
        weight,
        upper_bound,
    }
}

fn weight_of(route: &Option<Decoded>) -> f64 {
    route.as_ref().map_or(0.0, |r| r.weight)
}

/// A vehicle's route and the tasks it collects (indices into [`RouteGraph::tasks`]): those
/// it flies that were offered to it (a task edge another vehicle holds may be flown over,
/// collecting nothing).
type Block = (Option<Decoded>, Vec<usize>);

/// The allocation being improved.
struct Allocation {
    routes: Vec<Option<Decoded>>,
    owner: Vec<Option<usize>>,
}

impl Allocation {
    /// Vehicle `k` flies `block`'s route and owns exactly its tasks.
    fn assign(&mut self, k: usize, block: Block) {
        for o in self.owner.iter_mut().filter(|o| **o == Some(k)) {
            *o = None;
        }
        for t in block.1 {
            self.owner[t] = Some(k);
        }
        self.routes[k] = block.0;
    }
}

struct Search<'a> {
    g: &'a RouteGraph,
    metric: &'a TaskMetric,
    tasks: &'a [(Wp, Wp, f64)],
    vehicles: &'a [TeamVehicle],
    limits: TourLimits,
}

impl Search<'_> {
    /// Vehicle `k`'s best route over the free tasks and those owned by `pool`.
    fn best_over(&self, k: usize, owner: &[Option<usize>], pool: &[usize], rng: &mut Rng) -> Block {
        let offered = |o: &Option<usize>| o.is_none_or(|o| pool.contains(&o));
        let taken: Vec<(Wp, Wp)> = self
            .tasks
            .iter()
            .zip(owner)
            .filter(|(_, o)| !offered(o))
            .map(|(&(a, b, _), _)| (a, b))
            .collect();
        let g = self.g.restricted(&[], &[], &taken, &[]);
        let v = self.vehicles[k];
        let route = solve(
            &g,
            self.metric,
            v.start,
            v.dest,
            v.t_available,
            self.limits,
            rng,
        );
        let collected = route.as_ref().map_or_else(Vec::new, |r| {
            (0..self.tasks.len())
                .filter(|&t| offered(&owner[t]) && flies(&r.route, self.tasks[t]))
                .collect()
        });
        (route, collected)
    }

    /// Re-plan `i` over both vehicles' tasks and the free ones, then `j` over what is left;
    /// kept if the pair collects more. Returns whether it was kept.
    fn improve_pair(&self, plan: &mut Allocation, i: usize, j: usize, rng: &mut Rng) -> bool {
        let before = weight_of(&plan.routes[i]) + weight_of(&plan.routes[j]);
        let first = self.best_over(i, &plan.owner, &[i, j], rng);
        let mut owner = plan.owner.clone();
        for o in owner
            .iter_mut()
            .filter(|o| **o == Some(i) || **o == Some(j))
        {
            *o = None;
        }
        for &t in &first.1 {
            owner[t] = Some(i);
        }
        let second = self.best_over(j, &owner, &[j], rng);
        if weight_of(&first.0) + weight_of(&second.0) <= before + 1e-9 {
            return false;
        }
        plan.assign(j, (None, Vec::new()));
        plan.assign(i, first);
        plan.assign(j, second);
        true
    }
}

/// Whether `route` flies the task edge `t` (either way).
fn flies(route: &[Wp], t: (Wp, Wp, f64)) -> bool {
    route
        .windows(2)
        .any(|w| (w[0], w[1]) == (t.0, t.1) || (w[0], w[1]) == (t.1, t.0))
}
