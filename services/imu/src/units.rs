//! The conversion table between datasheet units (config keys) and SI (inside the model). Its text
//! is `docs/imu-units.md`, included here so that the docs and the code cannot drift apart; the
//! factors it names are [`strapsim_config::units`], the one units module of the workspace
//! (re-exported here), each with a test there. A test of [`crate::config`] holds the keys of the
//! table to the keys the reader accepts, both ways.
#![doc = ""]
#![doc = include_str!("../../../docs/imu-units.md")]

pub use strapsim_config::units::*;
