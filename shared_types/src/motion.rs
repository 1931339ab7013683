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
    fn with_against_and_across_the_current() {
        let c = [0.5, 0.0, 0.0];
        assert!((ground_speed(3.0, c, [1.0, 0.0, 0.0]) - 3.5).abs() < 1e-12);
        assert!((ground_speed(3.0, c, [-1.0, 0.0, 0.0]) - 2.5).abs() < 1e-12);
        assert!((ground_speed(3.0, c, [0.0, 1.0, 0.0]) - (9.0f64 - 0.25).sqrt()).abs() < 1e-12);
        assert_eq!(ground_speed(3.0, [0.0; 3], [0.0, 0.6, 0.8]), 3.0);
        assert!((straight_time(3.0, c, [0.0; 3], [350.0, 0.0, 0.0]) - 100.0).abs() < 1e-9);
    }
}
