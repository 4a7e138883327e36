//! strapsim-gnss: the GNSS (or vision) receiver of the aided chain (SPEC §9): from the truth
//! trajectory, position and velocity fixes of the antenna at a configurable rate, with a
//! receiver error model (white and Gauss–Markov position error, white velocity noise), the
//! antenna lever arm, output latency, outage windows and random dropouts. Pure: no clocks, no
//! I/O; reproducible from one seed.
//!
//! - [`GnssConfig`]: the `[gnss]` table validated (units in every key: `sigma_h_m`,
//!   `markov_tau_s`, `rate_hz`, `latency_s`, `lever_arm_m`), presets `single-point`, `sbas`,
//!   `rtk`, `vision` ([`PRESETS`], each file names its sources).
//! - [`Receiver`]: the error model as a [`strapsim_protocol::Stage`] (truth → gnss), one
//!   [`strapsim_protocol::GnssSample`] per epoch, fix or "no fix".
//! - [`Schedule`]: when each epoch's sample is valid and published, so that a filter merging
//!   the `gnss` topic with an IMU can promise the next sample's time
//!   ([`strapsim_protocol::Stage::horizon_ns`]) and let IMU samples flow meanwhile.
//!
//! | SPEC §9 | item |
//! |---|---|
//! | antenna position `r_b + C_nb l_a`, `δr = w + m`, Gauss–Markov discretisation | [`receiver`] |
//! | antenna velocity `v_n + C_nb (ω_nb_b × l_a)` + white noise | [`receiver`] |
//! | outages, dropouts, a fix's own 1σ | [`receiver`], [`GnssConfig::position_sigma_ned_m`] |

pub mod config;
pub mod receiver;

pub use config::{GnssConfig, GnssSpec, Outage, PRESETS, Preset, Quality, find_preset, unknown_preset};
pub use receiver::{GnssError, Receiver, Schedule};
