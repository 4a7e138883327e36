//! Every input a fuzzer found a fault with (`tests/fuzz-regressions/<target>/`), and every seed
//! of the fuzzers (`fuzz/seeds/<target>/`), replayed through what its target does
//! (`fuzz/exercise.rs`): each must end without a panic. `fuzz/README.md` says how to add one.

use std::path::Path;

#[path = "../../fuzz/exercise.rs"]
mod exercise;

/// Runs `f` on every file of `dir` (none if it does not exist); returns how many.
fn replay(dir: &Path, f: Exercise) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else { return 0 };
    let mut files: Vec<_> = entries.map(|e| e.expect("readable dir").path()).collect();
    files.sort();
    for file in &files {
        let bytes = std::fs::read(file).expect("readable input");
        let name = file.display().to_string();
        let outcome = std::panic::catch_unwind(|| f(&bytes));
        assert!(outcome.is_ok(), "{name} panicked (replay it: cargo fuzz run TARGET {name})");
    }
    files.len()
}

/// What a fuzz target does with one input.
type Exercise = fn(&[u8]);

const TARGETS: [(&str, Exercise); 4] = [
    ("scenario", exercise::scenario),
    ("imu_config", exercise::imu_config),
    ("csv", exercise::csv),
    ("raw", exercise::raw),
];

#[test]
fn every_input_a_fuzzer_found_a_fault_with_is_handled() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for (target, f) in TARGETS {
        replay(&root.join("tests/fuzz-regressions").join(target), f);
    }
}

#[test]
fn every_seed_of_the_fuzzers_is_handled() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for (target, f) in TARGETS {
        let n = replay(&root.join("fuzz/seeds").join(target), f);
        assert!(n > 0, "no seeds for {target}");
    }
}
