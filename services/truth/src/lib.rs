//! strapsim-truth: the truth trajectory and the ideal IMU (SPEC §3).
//!
//! A [`Trajectory`] (initial state + smooth motion segments, see [`config`]) is integrated by
//! [`TruthGenerator`], whose [`step`](TruthGenerator::step) yields, per IMU interval, the ideal
//! IMU sample (interval average of ω_ib_b and f_b) and the truth state at the interval's end.
//! Pure: no clocks, no I/O; the same code runs offline and as the live `truth` process.
//!
//! Frames are in the types of [`strapsim_nav::frame`]: segment commands in body axes
//! ([`profile::Command::Body`]) are `Vec3<Body>`, and the ODE right-hand side resolves every
//! vector in a typed frame, so C_nb and C_bn (`Dcm<Body, Ned>`, `Dcm<Ned, Body>`) cannot be
//! swapped. The ODE state itself and the wire samples are plain arrays.
//!
//! A recorded trajectory (sampled states) is interpolated by [`fitted::Fit`] and turned into the
//! same outputs by [`FittedGenerator`], through the same [`inverse_mechanization`].
//!
//! Not modelled: wind, sideslip and
//! angle of attack (the velocity stays with the body in every segment but `body`).

pub mod config;
pub mod fitted;
pub mod generator;
pub mod profile;
mod source;

pub use config::{HEIGHT_M, InitialSpec, Motion, SegmentKind, SegmentSpec, Trajectory, TrajectoryDoc};
pub use fitted::{Fit, FitError, FittedGenerator, Knot};
pub use generator::{
    IDEAL_TEMPERATURE_C, MAX_LAT_DEG, PlannedSegment, TruthError, TruthGenerator, initial_state,
    inverse_mechanization, plan,
};
