//! An upper bound on the weight any route can collect, at any number of tasks.
//!
//! A route from `start` to `dest` that collects the task set C flies each task edge once
//! (τ_k) and joins consecutive ones — start, the tasks in some order and orientation,
//! destination — by connections no shorter than the shortest-time metric d. Give each task k
//! half of the shortest connection that can lead into it (from the start or another task's
//! end) and half of the shortest that can leave it (to another task's end or the
//! destination): every connection of the route is at least the larger of the halves that
//! meet there, so the route's time is at least Σ_{k∈C} c_k with
//! c_k = τ_k + ½·(in_k + out_k). The heaviest C with Σ c_k ≤ T_available is then bounded by
//! the fractional knapsack over (w_k, c_k) — greedy by w_k / c_k, the last task taken in part.
//!
//! Loose where the subset DP of [`crate::exact`] is exact, but linear in the tasks once the
//! shortest times between their ends are known.

use crate::graph::{RouteGraph, ShortestTimes, Wp};

/// The fractional-knapsack bound on the weight of any route from `start` to `dest` within
/// `t_available` (0 when even the straight way home does not fit).
/// `ap` needs the shortest times between the start, the destination and the tasks' ends.
pub fn knapsack_bound(
    g: &RouteGraph,
    ap: &impl ShortestTimes,
    start: Wp,
    dest: Wp,
    t_available: f64,
) -> f64 {
    if ap.time(start, dest) > t_available || t_available.is_nan() {
        return 0.0;
    }
    let tasks = g.tasks();
    let ends: Vec<[Wp; 2]> = tasks.iter().map(|&(a, b, _)| [a, b]).collect();
    let nearest = |from: &[Wp], to: [Wp; 2], into: bool| -> f64 {
        from.iter()
            .flat_map(|&x| {
                to.iter()
                    .map(move |&y| if into { ap.time(x, y) } else { ap.time(y, x) })
            })
            .fold(f64::INFINITY, f64::min)
    };
    let mut items: Vec<(f64, f64)> = Vec::with_capacity(tasks.len());
    for (k, &(a, b, w)) in tasks.iter().enumerate() {
        let others: Vec<Wp> = ends
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != k)
            .flat_map(|(_, e)| *e)
            .collect();
        let mut sources = others.clone();
        sources.push(start);
        let mut sinks = others;
        sinks.push(dest);
        let tau = g.time(a, b).min(g.time(b, a));
        let into = nearest(&sources, [a, b], true);
        let out = nearest(&sinks, [a, b], false);
        let c = tau + 0.5 * (into + out);
        if c.is_finite() && w > 0.0 {
            items.push((w, c));
        }
    }
    items.sort_by(|x, y| (y.0 / y.1.max(1e-12)).total_cmp(&(x.0 / x.1.max(1e-12))));
    let mut room = t_available;
    let mut bound = 0.0;
    for (w, c) in items {
        if c <= room {
            room -= c;
            bound += w;
        } else {
            bound += w * (room / c).max(0.0);
            break;
        }
    }
    bound
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A line of waypoints 0 − 1 − 2 − 3 − 4 (100 s apart) with tasks on 1-2 (weight 5) and
    /// 3-4 (weight 7), and a 50 s shortcut 0 − 4; from 0 to 4.
    fn line() -> RouteGraph {
        let mut e: Vec<(Wp, Wp, f64, f64)> = (0..4)
            .map(|i| (i, i + 1, 100.0, [0.0, 5.0, 0.0, 7.0][i]))
            .collect();
        e.push((0, 4, 50.0, 0.0));
        RouteGraph::from_edges(5, &e)
    }

    #[test]
    fn the_bound_holds_the_best_route_and_follows_its_definition() {
        let g = line();
        let ap = g.all_pairs();
        // The route 0-1-2-3-4 flies both tasks in 400 s: with 400 s the bound allows 12.
        assert!(knapsack_bound(&g, &ap, 0, 4, 400.0) >= 12.0 - 1e-9);
        // By hand: task 1-2 costs 100 + ½(100 in from 0 + 100 out to 3) = 200 s; task 3-4
        // costs 100 + ½(50 in from 0 by the shortcut and 4 + 0 out, at the destination)
        // = 125 s. 250 s buys task 3-4 whole and 125/200 of task 1-2: 7 + 5 · 0.625.
        assert!((knapsack_bound(&g, &ap, 0, 4, 250.0) - 10.125).abs() < 1e-9);
        // Not even home in time: nothing.
        assert_eq!(knapsack_bound(&g, &ap, 0, 4, 49.0), 0.0);
    }
}
