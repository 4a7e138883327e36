//! The WGS84 Earth model of SPEC §2: radii of curvature, the chapter's normal gravity (eq. 3.42,
//! 3.43), Earth rate (3.36), transport rate (3.37) and the position rates.
//!
//! Not modelled: gravity anomalies and deflection of the vertical, polar motion, the geoid
//! (heights are above the ellipsoid).

use crate::frame::{Ned, Vec3};

/// WGS84 semi-major axis a, m.
pub const A: f64 = 6_378_137.0;
/// WGS84 flattening f.
pub const F: f64 = 1.0 / 298.257_223_563;
/// First eccentricity squared e² = f(2 − f).
pub const E2: f64 = F * (2.0 - F);
/// Earth rotation rate ω_ie, rad/s.
pub const OMEGA_IE: f64 = 7.292_115e-5;

/// Coefficients a1…a6 of the normal gravity formula (SPEC §2, chapter eq. 3.43).
pub const GRAVITY_A: [f64; 6] = [
    9.780_326_771_5,
    0.005_279_041_4,
    0.000_023_271_8,
    -0.000_003_087_691_089_1,
    0.000_000_004_397_731_1,
    0.000_000_000_000_721_1,
];

/// Position on the WGS84 ellipsoid.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Geodetic {
    /// Geodetic latitude φ, rad.
    pub lat_rad: f64,
    /// Longitude λ, rad.
    pub lon_rad: f64,
    /// Height above the ellipsoid h, m.
    pub alt_m: f64,
}

/// Radii of curvature of the ellipsoid at one latitude (SPEC §2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Radii {
    /// Meridian radius of curvature R_M = a(1−e²)/(1−e² sin²φ)^{3/2}, m.
    pub meridian_m: f64,
    /// Prime-vertical radius of curvature R_N = a/√(1−e² sin²φ), m.
    pub prime_vertical_m: f64,
}

/// Rates of the geodetic coordinates for a velocity (SPEC §2, inverse of eq. 3.30).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PositionRates {
    /// φ̇ = v_N/(R_M+h), rad/s.
    pub lat_rad_s: f64,
    /// λ̇ = v_E/((R_N+h) cos φ), rad/s.
    pub lon_rad_s: f64,
    /// ḣ = −v_D, m/s.
    pub alt_m_s: f64,
}

/// The latitude-dependent quantities every Earth term needs, computed once.

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EarthFrame {
    pub sin_lat: f64,
    pub cos_lat: f64,
    /// Meridian radius of curvature R_M, m.
    pub r_m: f64,
    /// Prime-vertical radius of curvature R_N, m.
    pub r_n: f64,
    /// Height h, m.
    pub alt_m: f64,
}

impl EarthFrame {
    pub fn at(lat_rad: f64, alt_m: f64) -> Self {
        let (sin_lat, cos_lat) = lat_rad.sin_cos();
        let Radii { meridian_m: r_m, prime_vertical_m: r_n } = radii_from_sin(sin_lat);
        Self { sin_lat, cos_lat, r_m, r_n, alt_m }
    }

    /// Earth rate in n, ω_ie_n = [ω cos φ, 0, −ω sin φ] (eq. 3.36).
    pub fn omega_ie_n(&self) -> Vec3<Ned> {
        Vec3::new(OMEGA_IE * self.cos_lat, 0.0, -OMEGA_IE * self.sin_lat)
    }

    /// Transport rate ω_en_n = [v_E/(R_N+h), −v_N/(R_M+h), −v_E tan φ/(R_N+h)] (eq. 3.37).
    pub fn omega_en_n(&self, v_n: Vec3<Ned>) -> Vec3<Ned> {
        let rn_h = self.r_n + self.alt_m;
        let rm_h = self.r_m + self.alt_m;
        Vec3::new(v_n.y() / rn_h, -v_n.x() / rm_h, -v_n.y() * self.sin_lat / (self.cos_lat * rn_h))
    }

    /// Normal gravity, down positive, g_n = [0, 0, g(φ, h)] (eq. 3.42).
    pub fn gravity_n(&self) -> Vec3<Ned> {
        Vec3::new(0.0, 0.0, gravity_from_sin(self.sin_lat, self.alt_m))
    }

    /// Position rates (φ̇, λ̇, ḣ) for velocity `v_n`.
    pub fn position_rates(&self, v_n: Vec3<Ned>) -> PositionRates {
        PositionRates {
            lat_rad_s: v_n.x() / (self.r_m + self.alt_m),
            lon_rad_s: v_n.y() / ((self.r_n + self.alt_m) * self.cos_lat),
            alt_m_s: -v_n.z(),
        }
    }
}

fn radii_from_sin(sin_lat: f64) -> Radii {
    let w2 = 1.0 - E2 * sin_lat * sin_lat;
    let w = w2.sqrt();
    let r_n = A / w;
    let r_m = A * (1.0 - E2) / (w2 * w);
    Radii { meridian_m: r_m, prime_vertical_m: r_n }
}

/// Radii of curvature R_M and R_N at latitude `lat_rad`.
pub fn radii(lat_rad: f64) -> Radii {
    radii_from_sin(lat_rad.sin())
}

/// Normal gravity g(φ, h) from sin φ (eq. 3.43), m/s²: [`gravity`] for a caller that has sin φ.
pub fn gravity_from_sin(sin_lat: f64, h: f64) -> f64 {
    let [a1, a2, a3, a4, a5, a6] = GRAVITY_A;
    let s2 = sin_lat * sin_lat;
    a1 * (1.0 + a2 * s2 + a3 * s2 * s2) + (a4 + a5 * s2) * h + a6 * h * h
}

/// Magnitude of normal gravity g(φ, h), m/s², with the chapter's formula (eq. 3.43). This is
/// plumb-bob gravity (gravitation plus centrifugal), so no separate centrifugal term is added.
pub fn gravity(lat_rad: f64, alt_m: f64) -> f64 {
    gravity_from_sin(lat_rad.sin(), alt_m)
}

/// ECEF coordinates (m) of a geodetic position.
pub fn geodetic_to_ecef(p: Geodetic) -> [f64; 3] {
    let (s, c) = p.lat_rad.sin_cos();
    let r_n = A / (1.0 - E2 * s * s).sqrt();
    let (sl, cl) = p.lon_rad.sin_cos();
    [(r_n + p.alt_m) * c * cl, (r_n + p.alt_m) * c * sl, (r_n * (1.0 - E2) + p.alt_m) * s]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Somigliana's closed form with the WGS84 defining constants and the second-order free-air
    /// height correction (NIMA TR8350.2, eq. 4-1 and 4-3): independent of the chapter's series.
    fn somigliana(lat: f64, h: f64) -> f64 {
        let gamma_e = 9.780_325_335_9;
        let k = 0.001_931_852_652_41;
        let m = 0.003_449_786_506_84;
        let s2 = lat.sin().powi(2);
        let g0 = gamma_e * (1.0 + k * s2) / (1.0 - E2 * s2).sqrt();
        g0 * (1.0 - 2.0 / A * (1.0 + F + m - 2.0 * F * s2) * h + 3.0 * h * h / (A * A))
    }

    #[test]
    fn gravity_equals_the_spec_formula() {
        let [a1, a2, a3, a4, a5, a6] = GRAVITY_A;
        for lat_deg in (-90..=90).step_by(5) {
            for h in [0.0, 1000.0, 5000.0, 10_000.0] {
                let s = (lat_deg as f64).to_radians().sin();
                let want =
                    a1 * (1.0 + a2 * s.powi(2) + a3 * s.powi(4)) + (a4 + a5 * s.powi(2)) * h + a6 * h * h;
                let got = gravity((lat_deg as f64).to_radians(), h);
                assert!((got - want).abs() <= 1e-12, "{lat_deg}° {h} m: {got} vs {want}");
            }
        }
    }

    #[test]
    fn gravity_agrees_with_somigliana_within_2e_6() {
        let mut worst: f64 = 0.0;
        for i in 0..=180 {
            let lat = (-90.0 + i as f64).to_radians();
            for j in 0..=20 {
                let h = 500.0 * j as f64;
                worst = worst.max((gravity(lat, h) - somigliana(lat, h)).abs());
            }
        }
        assert!(worst < 2e-6, "worst difference {worst} m/s²");
    }

    #[test]
    fn radii_have_their_known_values() {
        let r = radii(0.0);
        assert!((r.prime_vertical_m - A).abs() < 1e-9);
        assert!((r.meridian_m - A * (1.0 - E2)).abs() < 1e-9);
        let Radii { meridian_m: rm, prime_vertical_m: rn } = radii(90f64.to_radians());
        // At the pole both equal a²/b.
        let b = A * (1.0 - F);
        assert!((rm - A * A / b).abs() < 1e-6 && (rn - A * A / b).abs() < 1e-6);
    }

    #[test]
    fn position_rates_match_ecef_displacement() {
        // Move 1 mm/s north and east for 1 s: the ECEF displacement must match the velocity.
        let p = Geodetic { lat_rad: 0.7, lon_rad: 0.1, alt_m: 1234.0 };
        let e = EarthFrame::at(p.lat_rad, p.alt_m);
        let v = Vec3::<Ned>::new(3.0, 4.0, -5.0);
        let r = e.position_rates(v);
        let dt = 1e-3;
        let p2 = Geodetic {
            lat_rad: p.lat_rad + r.lat_rad_s * dt,
            lon_rad: p.lon_rad + r.lon_rad_s * dt,
            alt_m: p.alt_m + r.alt_m_s * dt,
        };
        let (a, b) = (geodetic_to_ecef(p), geodetic_to_ecef(p2));
        let d = [(b[0] - a[0]) / dt, (b[1] - a[1]) / dt, (b[2] - a[2]) / dt];
        let speed = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        assert!((speed - 50f64.sqrt()).abs() < 1e-5, "{speed}");
    }
}
