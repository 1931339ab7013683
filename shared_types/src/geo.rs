//! Geographic coordinates: WGS84 latitude/longitude to the mission's local east/north frame
//! and back.
//!
//! A geographic mission is flown in metres east and north of a datum (by default its start
//! waypoint) on the local tangent plane: geodetic → ECEF → ENU, exact on the WGS84
//! ellipsoid. A position's horizontal coordinates are those of its point on the ellipsoid
//! (h = 0); depth stays depth (positive down from the surface), so the plane's curvature
//! (≈ 196 m below the plane 50 km out) never enters the vertical. The inverse finds the
//! ellipsoid point with given east/north by Newton's method on the exact forward map, so a
//! round trip returns the point to well under a millimetre.

use serde::{Deserialize, Serialize};

/// WGS84 semi-major axis (m).
pub const WGS84_A: f64 = 6_378_137.0;
/// WGS84 flattening.
pub const WGS84_F: f64 = 1.0 / 298.257_223_563;

fn e2() -> f64 {
    WGS84_F * (2.0 - WGS84_F)
}

/// A geodetic position on WGS84: degrees, longitude east, latitude north.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LatLon {
    pub lat_deg: f64,
    pub lon_deg: f64,
}

impl LatLon {
    pub fn new(lat_deg: f64, lon_deg: f64) -> LatLon {
        LatLon { lat_deg, lon_deg }
    }
    /// Latitude in [-90, 90], longitude in [-180, 180], both finite.
    pub fn is_valid(&self) -> bool {
        self.lat_deg.is_finite()
            && self.lon_deg.is_finite()
            && self.lat_deg.abs() <= 90.0
            && self.lon_deg.abs() <= 180.0
    }
}

/// Earth-centred, earth-fixed coordinates (m) of a geodetic position at ellipsoidal height
/// `h` (m).
pub fn ecef(p: LatLon, h: f64) -> [f64; 3] {
    let (sp, cp) = p.lat_deg.to_radians().sin_cos();
    let (sl, cl) = p.lon_deg.to_radians().sin_cos();
    let n = WGS84_A / (1.0 - e2() * sp * sp).sqrt();
    [
        (n + h) * cp * cl,
        (n + h) * cp * sl,
        (n * (1.0 - e2()) + h) * sp,
    ]
}

/// The local frame of a mission: east and north metres on the tangent plane at `datum`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Datum {
    pub origin: LatLon,
    /// ECEF of the origin on the ellipsoid.
    #[serde(skip)]
    o: [f64; 3],
    /// Rows of the ECEF → ENU rotation: east, north, up.
    #[serde(skip)]
    r: [[f64; 3]; 3],
}

impl Datum {
    pub fn new(origin: LatLon) -> Datum {
        let (sp, cp) = origin.lat_deg.to_radians().sin_cos();
        let (sl, cl) = origin.lon_deg.to_radians().sin_cos();
        Datum {
            origin,
            o: ecef(origin, 0.0),
            r: [
                [-sl, cl, 0.0],
                [-sp * cl, -sp * sl, cp],
                [cp * cl, cp * sl, sp],
            ],
        }
    }

    /// East, north and up (m) of an ECEF point.
    pub fn enu_of_ecef(&self, x: [f64; 3]) -> [f64; 3] {
        let d = [x[0] - self.o[0], x[1] - self.o[1], x[2] - self.o[2]];
        let row = |k: usize| self.r[k][0] * d[0] + self.r[k][1] * d[1] + self.r[k][2] * d[2];
        [row(0), row(1), row(2)]
    }

    /// Local east/north (m) of a geodetic position (its point on the ellipsoid).
    pub fn to_local(&self, p: LatLon) -> [f64; 2] {
        let enu = self.enu_of_ecef(ecef(p, 0.0));
        [enu[0], enu[1]]
    }

    /// The geodetic position whose ellipsoid point has local east/north `en`: Newton's method
    /// on [`Datum::to_local`], started from a spherical guess (three or four steps reach
    /// 1e-9 m within hundreds of kilometres).
    pub fn to_geodetic(&self, en: [f64; 2]) -> LatLon {
        let m_per_deg_lat = WGS84_A * std::f64::consts::PI / 180.0;
        let cos0 = self.origin.lat_deg.to_radians().cos().max(1e-6);
        let mut p = LatLon::new(
            self.origin.lat_deg + en[1] / m_per_deg_lat,
            self.origin.lon_deg + en[0] / (m_per_deg_lat * cos0),
        );
        for _ in 0..12 {
            let f = self.to_local(p);
            let (de, dn) = (en[0] - f[0], en[1] - f[1]);
            if de.abs() < 1e-10 && dn.abs() < 1e-10 {
                break;
            }
            // Jacobian by central differences (1e-7° ≈ 1 cm): smooth, and exact enough for
            // quadratic convergence to the exact forward map's root.
            let h = 1e-7;
            let dl = |dlat: f64, dlon: f64| {
                let a = self.to_local(LatLon::new(p.lat_deg + dlat, p.lon_deg + dlon));
                let b = self.to_local(LatLon::new(p.lat_deg - dlat, p.lon_deg - dlon));
                [(a[0] - b[0]) / (2.0 * h), (a[1] - b[1]) / (2.0 * h)]
            };
            let j_lat = dl(h, 0.0);
            let j_lon = dl(0.0, h);
            let det = j_lat[0] * j_lon[1] - j_lon[0] * j_lat[1];
            if det.abs() < 1e-12 {
                break;
            }
            let d_lat = (de * j_lon[1] - j_lon[0] * dn) / det;
            let d_lon = (j_lat[0] * dn - de * j_lat[1]) / det;
            p = LatLon::new(p.lat_deg + d_lat, p.lon_deg + d_lon);
        }
        p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Hand-derived cases: on the equator at longitude 0 the tangent plane's east axis is the
    /// ECEF y axis and north the z axis, so a point on the equator at longitude λ lies
    /// a·sin λ east (and a·cos λ − a up), and a point on the prime meridian at latitude φ lies
    /// N(φ)(1 − e²)·sin φ north, N(φ) = a / √(1 − e² sin² φ).
    #[test]
    fn the_tangent_plane_at_the_equator_matches_the_hand_formulas() {
        let d = Datum::new(LatLon::new(0.0, 0.0));
        for lon in [0.01, 0.1, 0.45] {
            let en = d.to_local(LatLon::new(0.0, lon));
            let want = WGS84_A * f64::to_radians(lon).sin();
            assert!((en[0] - want).abs() < 1e-6, "{en:?} vs {want}");
            assert!(en[1].abs() < 1e-6);
        }
        let e2 = WGS84_F * (2.0 - WGS84_F);
        for lat in [0.01, 0.2, -0.4] {
            let en = d.to_local(LatLon::new(lat, 0.0));
            let s = f64::to_radians(lat).sin();
            let want = WGS84_A / (1.0 - e2 * s * s).sqrt() * (1.0 - e2) * s;
            assert!((en[1] - want).abs() < 1e-6, "{en:?} vs {want}");
            assert!(en[0].abs() < 1e-6);
        }
        // The poles: the semi-minor axis b = a(1 − f) = 6 356 752.314 245 m (published).
        let pole = ecef(LatLon::new(90.0, 0.0), 0.0);
        assert!((pole[2] - 6_356_752.314_245).abs() < 1e-5, "{pole:?}");
        assert!(pole[0].abs() < 1e-6 && pole[1].abs() < 1e-6);
    }

    /// The published series for the length of a degree on WGS84 (e.g. the NGA's "length of a
    /// degree" calculator): latitude 111 132.954 − 559.822·cos 2φ + 1.175·cos 4φ m, longitude
    /// 111 412.84·cos φ − 93.5·cos 3φ + 0.118·cos 5φ m. Over 0.01° (≈ 1.1 km) the tangent
    /// plane and the arc differ by far less than a centimetre.
    #[test]
    fn small_offsets_match_the_published_lengths_of_a_degree() {
        for lat in [0.0f64, 30.0, 45.0, 60.0, -72.5] {
            let r = lat.to_radians();
            let per_lat = 111_132.954 - 559.822 * (2.0 * r).cos() + 1.175 * (4.0 * r).cos();
            let per_lon = 111_412.84 * r.cos() - 93.5 * (3.0 * r).cos() + 0.118 * (5.0 * r).cos();
            let d = Datum::new(LatLon::new(lat - 0.005, 10.0));
            let en = d.to_local(LatLon::new(lat + 0.005, 10.0));
            assert!(
                (en[1] - 0.01 * per_lat).abs() < 0.01,
                "{lat}: {en:?} vs {per_lat}"
            );
            let d = Datum::new(LatLon::new(lat, 9.995));
            let en = d.to_local(LatLon::new(lat, 10.005));
            assert!(
                (en[0] - 0.01 * per_lon).abs() < 0.01,
                "{lat}: {en:?} vs {per_lon}"
            );
        }
    }

    #[test]
    fn a_round_trip_within_50_km_returns_the_point_to_a_centimetre() {
        for origin in [
            LatLon::new(0.0, 0.0),
            LatLon::new(43.2, 5.3),
            LatLon::new(-33.9, 151.2),
            LatLon::new(69.6, 18.9),
            LatLon::new(36.8, -121.9),
        ] {
            let d = Datum::new(origin);
            for k in 0..36 {
                let a = f64::from(k) * 10.0_f64.to_radians();
                for r in [10.0, 1_000.0, 20_000.0, 50_000.0] {
                    let en = [r * a.cos(), r * a.sin()];
                    let back = d.to_local(d.to_geodetic(en));
                    let err = (back[0] - en[0]).hypot(back[1] - en[1]);
                    assert!(err < 0.01, "{origin:?} {en:?}: {err} m");
                }
            }
            // And from the geodetic side: 0.4° (≈ 44 km) in each direction.
            for (dlat, dlon) in [(0.4, 0.0), (0.0, 0.4), (-0.3, 0.3), (0.2, -0.35)] {
                let p = LatLon::new(origin.lat_deg + dlat, origin.lon_deg + dlon);
                let q = d.to_geodetic(d.to_local(p));
                assert!((q.lat_deg - p.lat_deg).abs() < 1e-9, "{p:?} {q:?}");
                assert!((q.lon_deg - p.lon_deg).abs() < 1e-9, "{p:?} {q:?}");
            }
        }
    }
}
