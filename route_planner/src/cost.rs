//! Route cost (paper §3.2.3, eq. 14) — implemented as the paper intends, not as printed.
//!
//! Eq. 14 as printed is `|T_available − Σ Cost_℘| + Σ w_T`, a cost that is *minimised*, so
//! adding the weight would reward routes that collect **less**. The text is unambiguous about
//! the intent (eq. 3: maximise the weight, and use the time well without exceeding it; a big
//! penalty on overruns). We therefore minimise
//!
//! ```text
//! cost = (W_remaining − W_route) + α · |T_available − T_route| / T_available      (T_route ≤ T_available)
//! cost = W_remaining + α + OVERRUN_PENALTY · (1 + (T_route − T_available) / T_available)   otherwise
//! ```
//!
//! where W_remaining is the total weight still collectable and α is half the smallest weight
//! step, so the time term can never outweigh one unit of task weight: the order is
//! lexicographic, weight first, then the smallest remaining time. A cost of 0 would be every
//! task collected with no time left. With an exact-time expectation `T_route` is the sum of
//! the edges' expected times (straight line × (1 + allowance)).

/// Penalty per overrun route; larger than any weight difference.
pub const OVERRUN_PENALTY: f64 = 1.0e6;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RouteCost {
    pub t_available: f64,
    pub w_remaining: f64,
    pub alpha: f64,
}

impl RouteCost {
    /// `weights`: the remaining task weights.
    pub fn new(t_available: f64, weights: &[f64]) -> RouteCost {
        let mut ws: Vec<f64> = weights.iter().copied().filter(|w| *w > 0.0).collect();
        ws.sort_by(f64::total_cmp);
        // Smallest positive weight or difference between distinct weights: the finest step
        // by which two routes' weights can differ is at least this for single-task changes.
        let mut step = ws.first().copied().unwrap_or(1.0);
        for pair in ws.windows(2) {
            let d = pair[1] - pair[0];
            if d > 1e-9 {
                step = step.min(d);
            }
        }
        RouteCost {
            t_available,
            w_remaining: ws.iter().sum(),
            alpha: 0.5 * step,
        }
    }

    pub fn cost(&self, t_route: f64, weight: f64) -> f64 {
        let t = self.t_available.max(1e-9);
        if t_route <= self.t_available + crate::decode::TIME_EPS {
            (self.w_remaining - weight) + self.alpha * (self.t_available - t_route).abs() / t
        } else {
            self.w_remaining
                + self.alpha
                + OVERRUN_PENALTY * (1.0 + (t_route - self.t_available) / t)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn more_weight_always_wins_then_less_slack() {
        let c = RouteCost::new(9000.0, &[1.0, 2.0, 5.0]);
        assert!(
            c.cost(1000.0, 3.0) < c.cost(8999.0, 2.0),
            "weight dominates time"
        );
        assert!(
            c.cost(8900.0, 3.0) < c.cost(5000.0, 3.0),
            "then less remaining time"
        );
        assert!(
            c.cost(9100.0, 8.0) > c.cost(100.0, 0.0),
            "overruns are never preferred"
        );
        assert!(c.cost(9000.0, 8.0).abs() < 1e-12, "perfect route costs 0");
    }
}
