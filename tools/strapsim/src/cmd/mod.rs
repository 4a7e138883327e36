//! One module per command: its arguments (a clap `Args` struct) and its `run`.

pub mod allan;
pub mod bench;
#[cfg(feature = "zenoh")]
pub mod bridge;
pub mod calibrate;
pub mod compare;
pub mod denoise;
pub mod denoise_delay;
pub mod ekf;
pub mod gnss;
pub mod imu;
pub mod ins;
pub mod latency;
#[cfg(feature = "zenoh")]
pub mod latency_zenoh;
pub mod montecarlo;
pub mod protocol;
pub mod record;
pub mod replay;
pub mod report;
pub mod run;
pub mod scenarios;
pub mod stage;
pub mod topics;
pub mod truth;
