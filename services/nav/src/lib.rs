//! strapsim-nav: the pure navigation math every stage shares (SPEC §1, §2): the WGS84 Earth
//! model, normal gravity, Earth and transport rate, and frame-typed attitude (quaternion, DCM,
//! ZYX Euler). No IPC, no I/O.
//!
//! Frames are type parameters ([`frame`]): a [`Vec3<Body>`] and a [`Vec3<Ned>`] do not mix,
//! [`Rotation<Body, Ned>`] (the attitude `C_nb`) and [`Dcm<Body, Ned>`] apply only to body
//! vectors and compose only in the order their frames chain. The Earth terms return NED
//! vectors; results with several units are named structs ([`PositionRates`], [`Radii`]).
//! The INS mechanization and the truth ODE compute on these types; arrays appear only on the
//! wire and in CSV rows.
//!
//! Where each SPEC equation lives:
//!
//! | SPEC | item |
//! |---|---|
//! | §2 radii R_M, R_N | [`earth::radii`], [`earth::Radii`], [`earth::EarthFrame`] |
//! | §2 normal gravity (3.42, 3.43) | [`earth::gravity`], [`earth::EarthFrame::gravity_n`] |
//! | §2 Earth rate (3.36) | [`earth::EarthFrame::omega_ie_n`] |
//! | §2 transport rate (3.37) | [`earth::EarthFrame::omega_en_n`] |
//! | §2 position rates | [`earth::EarthFrame::position_rates`] |
//! | §1 attitude `q_nb`, C_nb, ZYX Euler | [`frame::Attitude`], [`frame::Dcm`], [`frame::Euler`] |
//! | §3 Euler rates → body rates | [`frame::Euler::body_rates`] |

pub mod earth;
pub mod frame;
pub mod near;

pub use earth::{EarthFrame, Geodetic, PositionRates, Radii};
pub use frame::{Attitude, Body, Dcm, Euler, Ned, Rotation, Vec3};

use strapsim_protocol::NavState;
use strapsim_protocol::csv::StateRow;

/// Position, velocity and attitude, frame-typed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    pub pos: Geodetic,
    /// Velocity w.r.t. Earth, NED, m/s.
    pub vel_n: Vec3<Ned>,
    /// C_nb (body → NED).
    pub att: Attitude,
}

impl State {
    pub fn from_wire(s: &NavState) -> Self {
        State {
            pos: Geodetic { lat_rad: s.lat_rad, lon_rad: s.lon_rad, alt_m: s.alt_m },
            vel_n: Vec3::from_array(s.vel_ned_m_s),
            att: Attitude::from_wxyz(s.q_nb),
        }
    }

    pub fn to_wire(&self) -> NavState {
        NavState {
            lat_rad: self.pos.lat_rad,
            lon_rad: self.pos.lon_rad,
            alt_m: self.pos.alt_m,
            vel_ned_m_s: self.vel_n.to_array(),
            q_nb: self.att.to_wxyz(),
        }
    }

    /// The CSV row of this state (degrees for angles).
    pub fn to_row(&self, seq: u64, sim_time_ns: i64) -> StateRow {
        let e = self.att.euler();
        StateRow {
            seq,
            sim_time_ns,
            lat_deg: self.pos.lat_rad.to_degrees(),
            lon_deg: self.pos.lon_rad.to_degrees(),
            alt_m: self.pos.alt_m,
            vel_ned_m_s: self.vel_n.to_array(),
            roll_deg: e.roll.to_degrees(),
            pitch_deg: e.pitch.to_degrees(),
            yaw_deg: e.yaw.to_degrees(),
        }
    }

    pub fn from_row(r: &StateRow) -> Self {
        State {
            pos: Geodetic {
                lat_rad: r.lat_deg.to_radians(),
                lon_rad: r.lon_deg.to_radians(),
                alt_m: r.alt_m,
            },
            vel_n: Vec3::from_array(r.vel_ned_m_s),
            att: Attitude::from_euler(Euler::from_degrees(r.roll_deg, r.pitch_deg, r.yaw_deg)),
        }
    }
}

/// The CSV row of a wire state.
pub fn row_from_wire(seq: u64, sim_time_ns: i64, s: &NavState) -> StateRow {
    State::from_wire(s).to_row(seq, sim_time_ns)
}

/// `sum += x` with Kahan compensation `comp` (the error of the previous additions, carried
/// to the next): what the truth integrator and the INS use to keep a long sum of small
/// increments exact to the last bits.
#[inline]
pub fn kahan_add(sum: &mut f64, comp: &mut f64, x: f64) {
    let y = x - *comp;
    let t = *sum + y;
    *comp = (t - *sum) - y;
    *sum = t;
}

/// Wraps an angle to (−180°, 180°].
pub fn wrap_deg(a: f64) -> f64 {
    let w = a.rem_euclid(360.0);
    if w > 180.0 { w - 360.0 } else { w }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_and_wire_states_round_trip() {
        let s = State {
            pos: Geodetic { lat_rad: 0.7, lon_rad: -2.1, alt_m: 1500.25 },
            vel_n: Vec3::new(100.0, -3.0, 0.5),
            att: Attitude::from_euler(Euler::from_degrees(25.0, -3.0, 179.0)),
        };
        let back = State::from_row(&s.to_row(1, 2));
        assert!((back.pos.lat_rad - s.pos.lat_rad).abs() < 1e-16);
        assert!(back.att.angle_to(&s.att) < 1e-15);
        let w = State::from_wire(&s.to_wire());
        assert_eq!(w.pos, s.pos);
        assert!(w.att.angle_to(&s.att) < 1e-16);
    }

    #[test]
    fn angles_wrap_to_plus_minus_180() {
        assert_eq!(wrap_deg(190.0), -170.0);
        assert_eq!(wrap_deg(-190.0), 170.0);
        assert_eq!(wrap_deg(180.0), 180.0);
        assert_eq!(wrap_deg(-180.0), 180.0);
        assert_eq!(wrap_deg(359.0), -1.0);
    }
}
