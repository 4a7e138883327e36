//! What each fuzz target does with its input, shared by the targets (`fuzz_targets/`) and by the
//! regression test that replays every input the fuzzers ever crashed on
//! (`tests/integration/fuzz_regressions.rs`, files in `tests/fuzz-regressions/<target>/`).
//! Any outcome but a panic, a hang, a huge allocation or a stack overflow is fine.

// Each fuzz target uses one of these functions.
#![allow(dead_code)]

use strapsim::scenario::Scenario;
use strapsim_imu::{ImuConfig, ImuErrorModel};
use strapsim_protocol::csv::{CsvReader, StateRow};
use strapsim_protocol::raw::decode;
use strapsim_protocol::{ImuSample, NavSample, SampleHeader, TruthSample};

/// The input as text: its longest UTF-8 prefix (as `arbitrary` makes a `&str` of fuzz bytes).
pub fn text(bytes: &[u8]) -> &str {
    match std::str::from_utf8(bytes) {
        Ok(t) => t,
        Err(e) => std::str::from_utf8(&bytes[..e.valid_up_to()]).expect("valid up to here"),
    }
}

/// The scenario loader: parse (core keys, segments), build every stage of the chain from its
/// table, plan the segments and take the first steps of the truth generator.
pub fn scenario(bytes: &[u8]) {
    let Ok(scenario) = Scenario::parse("fuzz.toml", text(bytes)) else { return };
    let _ = scenario.check_stages();
    if strapsim_truth::plan(&scenario.trajectory).is_err() {
        return;
    }
    let Ok(mut generator) = scenario.generator() else { return };
    let _ = generator.planned_samples();
    for _ in 0..3 {
        if !matches!(generator.step(), Ok(Some(_))) {
            break;
        }
    }
}

/// The IMU config reader, and the error model it configures on a few samples.
pub fn imu_config(bytes: &[u8]) {
    let Ok(config) = ImuConfig::parse("fuzz.toml", text(bytes)) else { return };
    let Ok(mut model) = ImuErrorModel::new(&config, 1, 100.0) else { return };
    for k in 0..3u64 {
        let ideal = ImuSample {
            header: SampleHeader::new(k, (k as i64 + 1) * 10_000_000),
            gyro_rad_s: [0.1, -0.2, 0.3],
            accel_m_s2: [0.5, 0.0, -9.8],
            temperature_c: 25.0,
        };
        model.process(&ideal);
    }
}

/// The protocol CSV readers, in both layouts (IMU and truth/nav state).
pub fn csv(bytes: &[u8]) {
    if let Ok(reader) = CsvReader::<_, ImuSample>::new(bytes, "fuzz.csv".into()) {
        for row in reader {
            if row.is_err() {
                break;
            }
        }
    }
    if let Ok(reader) = CsvReader::<_, StateRow>::new(bytes, "fuzz.csv".into()) {
        for row in reader {
            if row.is_err() {
                break;
            }
        }
    }
}

/// The raw-file decoder, for every record type a raw file holds.
pub fn raw(bytes: &[u8]) {
    let _ = decode::<ImuSample>(bytes, "fuzz.raw");
    let _ = decode::<TruthSample>(bytes, "fuzz.raw");
    let _ = decode::<NavSample>(bytes, "fuzz.raw");
}
