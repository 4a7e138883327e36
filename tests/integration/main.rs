//! Integration tests of the `strapsim` binary: real processes, real files and, for the live
//! chain, real iceoryx2 shared memory. One module per area.

mod allan;
mod common;
mod consumers;
mod denoise;
mod fuzz_regressions;
mod imu;
mod live;
mod offline;
mod stages;
