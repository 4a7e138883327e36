//! Integration tests of the `strapsim` binary: real processes, real files and, for the live
//! chain, real iceoryx2 shared memory. One module per area.

mod aided;
mod allan;
mod bad_input;
mod calibrate;
mod chapter;
mod common;
mod consumers;
mod denoise;
mod faults;
mod fuzz_regressions;
mod imu;
mod live;
mod montecarlo;
mod offline;
mod progress;
mod recorded;
mod replay;
mod report;
mod stages;
#[cfg(feature = "zenoh")]
mod zenoh;
