//! Clamped B-spline curves (paper eq. 9): evaluation with first and second derivatives.
//!
//! A curve of order K (degree K − 1) over m control points uses the clamped uniform knot
//! vector [0 ×K, 1/(m−K+1), …, 1 ×K], so it starts at the first control point, ends at the
//! last, and each span [u_j, u_{j+1}] lies in the convex hull of its K control points.
//! Basis functions come from the Cox–de Boor recursion; [`BasisTable`] precomputes them at
//! fixed parameters so the optimiser evaluates a candidate with K multiply-adds per sample.

pub type P3 = [f64; 3];

#[derive(Debug, Clone, PartialEq)]
pub struct BSpline {
    pub order: usize,
    pub knots: Vec<f64>,
    pub control: Vec<P3>,
}

/// Basis values of the K functions that are non-zero at one parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Basis<const K: usize> {
    /// Index of the first non-zero basis function (= span index − K + 1).
    pub first: usize,
    pub n: [f64; K],
    pub d1: [f64; K],
    pub d2: [f64; K],
}

/// Clamped uniform knot vector for `m` control points of order `k`.
pub fn clamped_knots(m: usize, k: usize) -> Vec<f64> {
    let spans = m + 1 - k;
    let mut knots = Vec::with_capacity(m + k);
    knots.extend(std::iter::repeat_n(0.0, k));
    for j in 1..spans {
        knots.push(j as f64 / spans as f64);
    }
    knots.extend(std::iter::repeat_n(1.0, k));
    knots
}

/// Index j of the knot span with knots[j] ≤ u < knots[j+1] (the last span for u = 1).
pub fn find_span(knots: &[f64], k: usize, m: usize, u: f64) -> usize {
    if u >= knots[m] {
        return m - 1;
    }
    let mut lo = k - 1;
    let mut hi = m;
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        if u < knots[mid] {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    lo
}

/// Non-zero basis functions of order K and their first two derivatives at `u`
/// (The NURBS Book, algorithm A2.3, specialised to derivatives up to order 2).
pub fn basis<const K: usize>(knots: &[f64], m: usize, u: f64) -> Basis<K> {
    let p = K - 1; // degree
    let span = find_span(knots, K, m, u);
    // ndu[j][r]: basis functions (upper triangle) and knot differences (lower).
    let mut ndu = [[0.0f64; K]; K];
    let mut left = [0.0f64; K];
    let mut right = [0.0f64; K];
    ndu[0][0] = 1.0;
    for j in 1..=p {
        left[j] = u - knots[span + 1 - j];
        right[j] = knots[span + j] - u;
        let mut saved = 0.0;
        for r in 0..j {
            ndu[j][r] = right[r + 1] + left[j - r];
            let temp = if ndu[j][r] != 0.0 {
                ndu[r][j - 1] / ndu[j][r]
            } else {
                0.0
            };
            ndu[r][j] = saved + right[r + 1] * temp;
            saved = left[j - r] * temp;
        }
        ndu[j][j] = saved;
    }
    let mut ders = [[0.0f64; K]; 3];
    for j in 0..=p {
        ders[0][j] = ndu[j][p];
    }
    let nd = 2.min(p);
    for r in 0..=p {
        let mut a = [[0.0f64; K]; 2];
        let (mut s1, mut s2) = (0usize, 1usize);
        a[0][0] = 1.0;
        for kk in 1..=nd {
            let mut d = 0.0;
            let rk = r as isize - kk as isize;
            let pk = p - kk;
            if r >= kk {
                let rk = rk as usize;
                a[s2][0] = if ndu[pk + 1][rk] != 0.0 {
                    a[s1][0] / ndu[pk + 1][rk]
                } else {
                    0.0
                };
                d = a[s2][0] * ndu[rk][pk];
            }
            let j1 = if rk >= -1 { 1 } else { (-rk) as usize };
            let j2 = if (r as isize - 1) <= pk as isize {
                kk - 1
            } else {
                p - r
            };
            for j in j1..=j2 {
                let idx = (rk + j as isize) as usize;
                a[s2][j] = if ndu[pk + 1][idx] != 0.0 {
                    (a[s1][j] - a[s1][j - 1]) / ndu[pk + 1][idx]
                } else {
                    0.0
                };
                d += a[s2][j] * ndu[idx][pk];
            }
            if r <= pk {
                a[s2][kk] = if ndu[pk + 1][r] != 0.0 {
                    -a[s1][kk - 1] / ndu[pk + 1][r]
                } else {
                    0.0
                };
                d += a[s2][kk] * ndu[r][pk];
            }
            ders[kk][r] = d;
            std::mem::swap(&mut s1, &mut s2);
        }
    }
    // Multiply through by the correct factors p!/(p−k)!.
    let mut factor = p as f64;
    for row in ders.iter_mut().take(nd + 1).skip(1) {
        for v in row.iter_mut() {
            *v *= factor;
        }
        factor *= (p - 1) as f64;
    }
    Basis {
        first: span + 1 - K,
        n: ders[0],
        d1: ders[1],
        d2: ders[2],
    }
}

impl BSpline {
    /// Clamped uniform cubic-or-other spline through `control` (first and last are the ends).
    pub fn clamped(order: usize, control: Vec<P3>) -> BSpline {
        let knots = clamped_knots(control.len(), order);
        BSpline {
            order,
            knots,
            control,
        }
    }

    /// Position, first and second derivative at parameter `u` ∈ [0, 1] (order 4 only).
    pub fn eval(&self, u: f64) -> (P3, P3, P3) {
        let b = basis::<4>(&self.knots, self.control.len(), u.clamp(0.0, 1.0));
        combine(&b, &self.control)
    }

    pub fn spans(&self) -> usize {
        self.control.len() + 1 - self.order
    }
}

/// Σ N_i P_i and the derivative sums for one basis record.
#[inline]
pub fn combine<const K: usize>(b: &Basis<K>, control: &[P3]) -> (P3, P3, P3) {
    let mut p = [0.0; 3];
    let mut d1 = [0.0; 3];
    let mut d2 = [0.0; 3];
    for i in 0..K {
        let c = control[b.first + i];
        for a in 0..3 {
            p[a] += b.n[i] * c[a];
            d1[a] += b.d1[i] * c[a];
            d2[a] += b.d2[i] * c[a];
        }
    }
    (p, d1, d2)
}

/// Basis records at fixed parameters, for a fixed number of control points.
#[derive(Debug, Clone)]
pub struct BasisTable {
    pub u: Vec<f64>,
    pub basis: Vec<Basis<4>>,
    /// Index into `u` of the first sample of each span, plus a final entry = len.
    pub span_start: Vec<usize>,
}

impl BasisTable {
    /// `per_span` samples per span (uniform in u), plus u = 1, for `m` control points.
    pub fn new(m: usize, per_span: usize) -> BasisTable {
        let knots = clamped_knots(m, 4);
        let spans = m - 3;
        let mut u = Vec::with_capacity(spans * per_span + 1);
        let mut span_start = Vec::with_capacity(spans + 1);
        for s in 0..spans {
            span_start.push(u.len());
            for j in 0..per_span {
                u.push((s as f64 + j as f64 / per_span as f64) / spans as f64);
            }
        }
        u.push(1.0);
        span_start.push(u.len() - 1);
        let basis = u.iter().map(|&x| basis::<4>(&knots, m, x)).collect();
        BasisTable {
            u,
            basis,
            span_start,
        }
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // index loops mirror the hand-computed tables
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn knot_vector_is_clamped_uniform() {
        assert_eq!(
            clamped_knots(8, 4),
            vec![0.0, 0.0, 0.0, 0.0, 0.2, 0.4, 0.6, 0.8, 1.0, 1.0, 1.0, 1.0]
        );
    }

    #[test]
    fn single_span_cubic_is_the_bernstein_bezier() {
        // 4 control points, order 4: the basis is the cubic Bernstein basis. Hand values at
        // u = 0.25: (1−u)^3 = 27/64, 3u(1−u)^2 = 27/64, 3u^2(1−u) = 9/64, u^3 = 1/64.
        let knots = clamped_knots(4, 4);
        let b = basis::<4>(&knots, 4, 0.25);
        let expect = [27.0 / 64.0, 27.0 / 64.0, 9.0 / 64.0, 1.0 / 64.0];
        for i in 0..4 {
            assert!(close(b.n[i], expect[i], 1e-12), "{:?}", b.n);
        }
        // Derivatives of the Bernstein basis at u = 0.25: -3(1-u)^2, 3(1-u)(1-3u), 3u(2-3u), 3u^2.
        let d1 = [
            -3.0 * 0.5625,
            3.0 * 0.75 * 0.25,
            3.0 * 0.25 * 1.25,
            3.0 * 0.0625,
        ];
        for i in 0..4 {
            assert!(close(b.d1[i], d1[i], 1e-12), "{:?}", b.d1);
        }
        // Second derivatives: 6(1-u), 6(3u-2)... = [6(1-u), 18u-12, 6-18u, 6u].
        let d2 = [4.5, 18.0 * 0.25 - 12.0, 6.0 - 18.0 * 0.25, 1.5];
        for i in 0..4 {
            assert!(close(b.d2[i], d2[i], 1e-12), "{:?}", b.d2);
        }
    }

    #[test]
    fn partition_of_unity_and_derivative_sums_vanish() {
        let m = 8;
        let knots = clamped_knots(m, 4);
        for k in 0..=100 {
            let u = k as f64 / 100.0;
            let b = basis::<4>(&knots, m, u);
            assert!(close(b.n.iter().sum::<f64>(), 1.0, 1e-12));
            assert!(close(b.d1.iter().sum::<f64>(), 0.0, 1e-9));
            assert!(close(b.d2.iter().sum::<f64>(), 0.0, 1e-7));
            assert!(b.n.iter().all(|v| *v >= -1e-15));
        }
    }

    #[test]
    fn curve_interpolates_its_end_points_and_stays_in_the_convex_hull() {
        let ctrl: Vec<P3> = vec![
            [0.0, 0.0, 10.0],
            [100.0, 50.0, 20.0],
            [200.0, -80.0, 5.0],
            [300.0, 30.0, 60.0],
            [400.0, 0.0, 40.0],
            [500.0, 90.0, 30.0],
            [600.0, 10.0, 20.0],
            [700.0, 0.0, 50.0],
        ];
        let c = BSpline::clamped(4, ctrl.clone());
        let (p0, _, _) = c.eval(0.0);
        let (p1, _, _) = c.eval(1.0);
        assert_eq!(p0, ctrl[0]);
        for a in 0..3 {
            assert!(close(p1[a], ctrl[7][a], 1e-9));
        }
        // Each span lies in the bounding box of its four control points.
        let spans = c.spans();
        for k in 0..=1000 {
            let u = k as f64 / 1000.0;
            let s = ((u * spans as f64) as usize).min(spans - 1);
            let (p, _, _) = c.eval(u);
            for a in 0..3 {
                let lo = ctrl[s..s + 4]
                    .iter()
                    .map(|q| q[a])
                    .fold(f64::INFINITY, f64::min);
                let hi = ctrl[s..s + 4]
                    .iter()
                    .map(|q| q[a])
                    .fold(f64::NEG_INFINITY, f64::max);
                assert!(p[a] >= lo - 1e-9 && p[a] <= hi + 1e-9);
            }
        }
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let ctrl: Vec<P3> = (0..8)
            .map(|i| {
                let x = i as f64;
                [
                    x * 100.0,
                    (x * 1.3).sin() * 80.0,
                    50.0 + (x * 0.7).cos() * 20.0,
                ]
            })
            .collect();
        let c = BSpline::clamped(4, ctrl);
        let h = 1e-6;
        for k in 1..99 {
            let u = k as f64 / 100.0;
            let (_, d1, d2) = c.eval(u);
            let (pp, d1p, _) = c.eval(u + h);
            let (pm, d1m, _) = c.eval(u - h);
            for a in 0..3 {
                let fd1 = (pp[a] - pm[a]) / (2.0 * h);
                let fd2 = (d1p[a] - d1m[a]) / (2.0 * h);
                assert!(close(d1[a], fd1, 1e-3 * (1.0 + fd1.abs())), "d1 at {u}");
                // d2 jumps at knots; skip samples straddling one.
                if (u * 5.0 - (u * 5.0).round()).abs() > 1e-3 {
                    assert!(close(d2[a], fd2, 1e-2 * (1.0 + fd2.abs())), "d2 at {u}");
                }
            }
        }
    }

    #[test]
    fn basis_table_matches_direct_evaluation() {
        let t = BasisTable::new(8, 6);
        assert_eq!(t.u.len(), 5 * 6 + 1);
        assert_eq!(t.span_start, vec![0, 6, 12, 18, 24, 30]);
        let knots = clamped_knots(8, 4);
        for (u, b) in t.u.iter().zip(&t.basis) {
            assert_eq!(*b, basis::<4>(&knots, 8, *u));
        }
    }
}
