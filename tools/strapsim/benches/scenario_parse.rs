//! Scenario loading against the number of segments: the time of `Scenario::parse` (TOML,
//! validation of every segment) and of `plan` (every segment compiled from the state it starts
//! in) for 20 000 and 200 000 segments, best of 3. Both should grow linearly.
//!
//! Run: `cargo bench --bench scenario_parse`

use std::hint::black_box;
use std::time::Instant;

use strapsim::scenario::Scenario;

/// A scenario of `n` segments: cruise, turn, accelerate and climb in turn (every kind that plans
/// from the state it starts in).
fn scenario(n: usize) -> String {
    let mut s = String::from(
        "imu_rate_hz = 100.0\nduration_s = 1.0\n[initial]\nlat_deg = 45.0\nlon_deg = 7.5\nalt_m = 1000.0\n\
         speed_m_s = 100.0\n",
    );
    for i in 0..n {
        s.push_str(match i % 8 {
            0 | 4 => "[[segment]]\nkind = \"cruise\"\nduration_s = 1.0\n",
            1 | 5 => "[[segment]]\nkind = \"turn\"\nheading_change_deg = 90.0\nbank_deg = 20.0\n",
            2 => "[[segment]]\nkind = \"accelerate\"\nduration_s = 2.0\ntarget_speed_m_s = 120.0\n",
            6 => "[[segment]]\nkind = \"accelerate\"\nduration_s = 2.0\ntarget_speed_m_s = 100.0\n",
            _ => "[[segment]]\nkind = \"climb\"\naltitude_change_m = 300.0\npitch_deg = 5.0\n",
        });
    }
    s
}

fn best_of_3(mut f: impl FnMut()) -> f64 {
    (0..3)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

fn main() {
    println!("scenario_parse: Scenario::parse and plan of n segments, best of 3, one core");
    for n in [20_000, 200_000] {
        let text = scenario(n);
        let parse = best_of_3(|| {
            black_box(Scenario::parse("bench.toml", &text).expect("valid scenario"));
        });
        let s = Scenario::parse("bench.toml", &text).expect("valid scenario");
        let plan = best_of_3(|| {
            black_box(strapsim_truth::plan(&s.trajectory).expect("flyable"));
        });
        let generator = best_of_3(|| {
            black_box(s.generator().expect("flyable").planned_samples());
        });
        println!(
            "  {n:>7} segments ({:.1} MB): parse {:.3} s, plan {:.3} s, generator + planned_samples {:.3} s",
            text.len() as f64 / 1e6,
            parse,
            plan,
            generator
        );
    }
}
