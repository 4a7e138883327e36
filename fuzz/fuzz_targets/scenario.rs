//! Fuzz target `scenario`: see `exercise::scenario`.
#![no_main]

#[path = "../exercise.rs"]
mod exercise;

libfuzzer_sys::fuzz_target!(|bytes: &[u8]| exercise::scenario(bytes));
