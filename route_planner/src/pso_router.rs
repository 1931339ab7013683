//! The paper's PSO router (§3.2, Fig. 3): particles are priority vectors over waypoints,
//! moved by eq. 10 and scored by decoding them into routes.

use rand::RngExt;
use shared_types::mission::{PsoConfig, StopRule};
use shared_types::pso::Swarm;
use shared_types::rng::Rng;

use crate::cost::{OVERRUN_PENALTY, RouteCost};
use crate::decode::{DecodeScratch, Decoded, Decoder};
use crate::exact::pad_route;
use crate::local_search::{TaskSequenceSearch, encode_route};

/// Result of one PSO call.
#[derive(Debug, Clone)]
pub struct PsoOutcome {
    pub best: Decoded,
    pub cost: f64,
    /// Global-best cost after initialisation and after each iteration.
    pub history: Vec<f64>,
    pub evaluations: u64,
}

/// Cost of a particle that decodes to nothing (cannot happen on feasible problems).
const UNDECODABLE: f64 = 10.0 * OVERRUN_PENALTY;

/// Settings of the memetic step (`memetic = false` runs the paper's PSO verbatim).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Memetic {
    pub enabled: bool,
    /// Perturbation restarts per global-best improvement.
    pub kicks: u32,
}

/// Run the PSO router.
///
/// With `memetic.enabled`, every time the global best improves its route is reduced to its
/// task sequence and improved by local search ([`TaskSequenceSearch`]), followed by `kicks`
/// perturbation restarts (half drop one or two tasks of the best sequence, half start from
/// a random particle's personal best), each descended with random improving moves. The best
/// result is written back into the swarm ([`encode_route`], [`Swarm::inject`]). At the end
/// the route is padded to use the remaining time ([`pad_route`]).
pub fn pso_route(
    decoder: &Decoder,
    cost: &RouteCost,
    cfg: &PsoConfig,
    priority_bound: f64,
    memetic: Memetic,
    stop: StopRule,
    rng: &mut Rng,
) -> Option<PsoOutcome> {
    let n = decoder.graph.len();
    let mut swarm = Swarm::new(
        cfg,
        vec![-priority_bound; n],
        vec![priority_bound; n],
        0.2,
        rng,
    );
    let mut evaluations = 0u64;
    let mut scratch = DecodeScratch::default();
    let mut f = |x: &[f64], _bound: f64| -> f64 {
        evaluations += 1;
        match decoder.decode_with(x, &mut scratch) {
            Some((time, weight)) => cost.cost(time, weight),
            None => UNDECODABLE,
        }
    };
    let mut ls = TaskSequenceSearch::new(
        decoder.graph,
        decoder.start,
        decoder.dest,
        decoder.t_available,
    );
    let mut last_learned = f64::INFINITY;
    let mut learn = |swarm: &mut Swarm, rng: &mut Rng| {
        let (x, c) = swarm.best();
        if !memetic.enabled || c >= last_learned {
            return;
        }
        last_learned = c;
        let Some(d) = decoder.decode(x) else { return };
        let Some((mut best, mut bt, mut bw)) = ls.improve(ls.sequence_of(&d.route), None) else {
            return;
        };
        for kick in 0..memetic.kicks {
            let mut start = best.clone();
            if kick % 2 == 1 {
                let p = rng.random_range(0..swarm.particles());
                match decoder.decode(swarm.personal_best(p)) {
                    Some(d) => start = ls.sequence_of(&d.route),
                    None => continue,
                }
            } else if !start.is_empty() {
                let drop = 1 + rng.random_range(0..2usize.min(start.len()));
                for _ in 0..drop {
                    let i = rng.random_range(0..start.len());
                    start.remove(i);
                }
            }
            if let Some((s, t, w)) = ls.improve(start, Some(rng))
                && (w > bw + 1e-9 || (w + 1e-9 >= bw && t < bt))
            {
                (best, bt, bw) = (s, t, w);
            }
        }
        let Some(route) = ls.route_of(&best) else {
            return;
        };
        let Some((t, w)) = decoder.graph.evaluate(&route) else {
            return;
        };
        let c2 = cost.cost(t, w);
        if c2 < c {
            swarm.inject(&encode_route(&route, n, priority_bound), c2);
            last_learned = c2;
        }
    };
    swarm.evaluate(&mut f);
    learn(&mut swarm, rng);
    let mut history = Vec::with_capacity(cfg.iterations as usize + 1);
    history.push(swarm.best().1);
    for it in 0..cfg.iterations {
        swarm.step(cfg, it, rng, &mut f);
        learn(&mut swarm, rng);
        history.push(swarm.best().1);
        if stop.should_stop(&history, true) {
            break;
        }
    }
    let (x, c) = swarm.best();
    let mut best = decoder.decode(x)?;
    let mut final_cost = c;
    if memetic.enabled {
        best = pad_route(decoder.graph, best, decoder.t_available, usize::MAX);
        final_cost = cost.cost(best.time, best.weight);
    }
    Some(PsoOutcome {
        best,
        cost: final_cost,
        history,
        evaluations,
    })
}
