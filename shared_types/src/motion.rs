//! Speed over ground of a vehicle holding a straight course through a uniform current.
//!
//! To track direction ê at speed V through the water in a current c, the vehicle heads so
//! that its water velocity w (|w| = V) plus c points along ê (it crabs): w = λê − c with
//! |w| = V gives λ = c·ê + √((c·ê)² − |c|² + V²), the speed over ground. Both planners use this
//! to predict times (T_expected, T_path, the time a moving obstacle is passed), and the
//! emulator's guidance flies exactly this way.

/// Speed over ground along the unit direction `dir`; requires |current| < `speed` (mission
/// validation guarantees it), otherwise falls back to `speed − |current|` (at least 1 % of V).
pub fn ground_speed(speed: f64, current: [f64; 3], dir: [f64; 3]) -> f64 {
    let along = current[0] * dir[0] + current[1] * dir[1] + current[2] * dir[2];
    let c2 = current[0] * current[0] + current[1] * current[1] + current[2] * current[2];
    let disc = along * along - c2 + speed * speed;
    let v = if disc > 0.0 { along + disc.sqrt() } else { 0.0 };
    v.max(0.01 * speed).max(speed - c2.sqrt())
}

/// Flight time of chords `d` at speed `speed` through the water in `current`, without a
/// per-chord normalisation: with a = c·d, k = V² − |c|², the ground speed along d is
/// (a + √(a² + k|d|²))/|d|, so the time is |d|²/(a + √(a² + k|d|²)) = (√(a² + k|d|²) − a)/k
/// — one square root, no division. Equal to `|d| / ground_speed(..)` whenever |c| < V (the
/// lower clamps of [`ground_speed`] only act when the current is as fast as the vehicle).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChordTimer {
    speed: f64,
    current: [f64; 3],
    k: f64,
    inv_k: f64,
}

impl ChordTimer {
    pub fn new(speed: f64, current: [f64; 3]) -> ChordTimer {
        let c2 = current[0] * current[0] + current[1] * current[1] + current[2] * current[2];
        let k = speed * speed - c2;
        ChordTimer {
            speed,
            current,
            k,
            inv_k: if k > 0.0 { 1.0 / k } else { 0.0 },
        }
    }

    #[inline]
    pub fn time(&self, d: [f64; 3]) -> f64 {
        let l2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        if self.k > 0.0 {
            self.crabbed(d, l2)
        } else if l2 > 0.0 {
            let l = l2.sqrt();
            l / ground_speed(self.speed, self.current, [d[0] / l, d[1] / l, d[2] / l])
        } else {
            0.0
        }
    }
}

impl ChordTimer {
    #[inline(always)]
    fn crabbed(&self, d: [f64; 3], l2: f64) -> f64 {
        let a = self.current[0] * d[0] + self.current[1] * d[1] + self.current[2] * d[2];
        ((a * a + self.k * l2).sqrt() - a) * self.inv_k
    }

    /// [`ChordTimer::time`] of many chords given per axis (`dx[i]`, `dy[i]`, `dz[i]`), with
    /// their squared lengths: the same arithmetic, in a loop the compiler vectorises.
    #[inline(always)]
    pub fn times(&self, dx: &[f64], dy: &[f64], dz: &[f64], l2: &mut [f64], out: &mut [f64]) {
        let n = out
            .len()
            .min(dx.len())
            .min(dy.len())
            .min(dz.len())
            .min(l2.len());
        let (dx, dy, dz, l2, out) = (&dx[..n], &dy[..n], &dz[..n], &mut l2[..n], &mut out[..n]);
        for i in 0..n {
            l2[i] = dx[i] * dx[i] + dy[i] * dy[i] + dz[i] * dz[i];
        }
        if self.k > 0.0 {
            for i in 0..n {
                out[i] = self.crabbed([dx[i], dy[i], dz[i]], l2[i]);
            }
        } else {
            for i in 0..n {
                out[i] = self.time([dx[i], dy[i], dz[i]]);
            }
        }
    }
}

/// Time to fly the straight segment `a` → `b`.
pub fn straight_time(speed: f64, current: [f64; 3], a: [f64; 3], b: [f64; 3]) -> f64 {
    let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    if len <= 0.0 {
        return 0.0;
    }
    len / ground_speed(speed, current, [d[0] / len, d[1] / len, d[2] / len])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_chord_timer_equals_length_over_ground_speed() {
        for c in [
            [0.0, 0.0, 0.0],
            [0.15, -0.1, 0.0],
            [0.9, 0.4, -0.2],
            [-2.0, 1.0, 0.0],
        ] {
            let timer = ChordTimer::new(3.0, c);
            for d in [
                [10.0, 0.0, 0.0],
                [-3.0, 4.0, 1.0],
                [0.1, -0.2, 5.0],
                [-7.0, -7.0, -7.0],
            ] {
                let l: f64 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                let l = l.sqrt();
                let want = l / ground_speed(3.0, c, [d[0] / l, d[1] / l, d[2] / l]);
                let got = timer.time(d);
                assert!(
                    (got - want).abs() < 1e-12 * want.max(1.0),
                    "{c:?} {d:?}: {got} vs {want}"
                );
            }
            assert_eq!(timer.time([0.0; 3]), 0.0);
        }
        // A current as fast as the vehicle: the clamped formula.
        let t = ChordTimer::new(1.0, [1.0, 0.0, 0.0]).time([-1.0, 0.0, 0.0]);
        assert!((t - 1.0 / ground_speed(1.0, [1.0, 0.0, 0.0], [-1.0, 0.0, 0.0])).abs() < 1e-12);
    }

    #[test]
    fn with_against_and_across_the_current() {
        let c = [0.5, 0.0, 0.0];
        assert!((ground_speed(3.0, c, [1.0, 0.0, 0.0]) - 3.5).abs() < 1e-12);
        assert!((ground_speed(3.0, c, [-1.0, 0.0, 0.0]) - 2.5).abs() < 1e-12);
        assert!((ground_speed(3.0, c, [0.0, 1.0, 0.0]) - (9.0f64 - 0.25).sqrt()).abs() < 1e-12);
        assert_eq!(ground_speed(3.0, [0.0; 3], [0.0, 0.6, 0.8]), 3.0);
        assert!((straight_time(3.0, c, [0.0; 3], [350.0, 0.0, 0.0]) - 100.0).abs() < 1e-9);
    }
}
