//! Fuzz target `imu_config`: see `exercise::imu_config`.
#![no_main]

#[path = "../exercise.rs"]
mod exercise;

libfuzzer_sys::fuzz_target!(|bytes: &[u8]| exercise::imu_config(bytes));
