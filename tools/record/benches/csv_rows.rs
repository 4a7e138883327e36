//! The recorder's CPU per CSV row on one core, without the bus: the five topics of the plain
//! demo chain (truth, imu/ideal, imu/raw, imu/clean, nav) pushed through their
//! [`TopicRecorder`]s into files in a temporary folder, interleaved as the live recorder meets
//! them, with values like a flight's (full random mantissas). Best of 5 rounds, and per payload
//! type. Times are this thread's CPU time (`CLOCK_THREAD_CPUTIME_ID`), so a machine busy with
//! other work stretches them less than wall time.
//!
//! Run: `cargo bench -p strapsim-record --bench csv_rows`

use std::hint::black_box;

use strapsim_protocol::{ImuSample, NavSample, NavState, SampleHeader, Topic, TruthSample};
use strapsim_record::{Format, Start, TopicRecorder};

const ROWS: u64 = 200_000;

/// CPU time of this thread, s.
fn cpu_s() -> f64 {
    let mut t = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes the timespec it is given.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) };
    t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9
}

/// SplitMix64: fixed-seed values.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in [-1, 1).
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

fn imu(k: u64, r: &mut Rng) -> ImuSample {
    ImuSample {
        header: SampleHeader::new(k, (k as i64 + 1) * 10_000_000),
        gyro_rad_s: [1e-3 * r.unit(), 1e-3 * r.unit(), 0.05 * r.unit()],
        accel_m_s2: [0.2 * r.unit(), 0.3 * r.unit(), -9.8 + 0.1 * r.unit()],
        temperature_c: 25.0 + r.unit(),
    }
}

fn state(r: &mut Rng) -> NavState {
    let (a, b, c) = (0.1 * r.unit(), 0.05 * r.unit(), 3.0 * r.unit());
    let (ha, hb, hc) = (a / 2.0, b / 2.0, c / 2.0);
    let (sa, ca) = ha.sin_cos();
    let (sb, cb) = hb.sin_cos();
    let (sc, cc) = hc.sin_cos();
    NavState {
        lat_rad: 0.785 + 1e-4 * r.unit(),
        lon_rad: 0.122 + 1e-4 * r.unit(),
        alt_m: 1000.0 + 50.0 * r.unit(),
        vel_ned_m_s: [100.0 * r.unit(), 100.0 * r.unit(), r.unit()],
        q_nb: [
            ca * cb * cc + sa * sb * sc,
            sa * cb * cc - ca * sb * sc,
            ca * sb * cc + sa * cb * sc,
            ca * cb * sc - sa * sb * cc,
        ],
    }
}

fn main() {
    let dir = std::env::temp_dir().join(format!("strapsim-bench-csv-rows-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a temporary folder");
    let mut r = Rng(2026);
    let truth: Vec<TruthSample> = (0..ROWS)
        .map(|k| TruthSample { header: SampleHeader::new(k, k as i64 * 10_000_000), state: state(&mut r) })
        .collect();
    let nav: Vec<NavSample> = (0..ROWS)
        .map(|k| NavSample { header: SampleHeader::new(k, k as i64 * 10_000_000), state: state(&mut r) })
        .collect();
    let imus: [Vec<ImuSample>; 3] = core::array::from_fn(|_| (0..ROWS).map(|k| imu(k, &mut r)).collect());
    println!("csv_rows: {ROWS} rows per topic, one core, CPU time, best of 5 rounds");
    let mut best = [f64::INFINITY; 3];
    for _ in 0..5 {
        // Each payload type alone.
        let t = cpu_s();
        let mut rec = TopicRecorder::<TruthSample>::create(&dir, Topic::TRUTH, Format::Csv, Start::FromFirst)
            .expect("creates");
        for s in &truth {
            black_box(rec.push(s).expect("writes"));
        }
        rec.finish().expect("flushes");
        best[0] = best[0].min((cpu_s() - t) / ROWS as f64);
        let t = cpu_s();
        let mut rec = TopicRecorder::<ImuSample>::create(&dir, Topic::IMU_RAW, Format::Csv, Start::FromFirst)
            .expect("creates");
        for s in &imus[1] {
            black_box(rec.push(s).expect("writes"));
        }
        rec.finish().expect("flushes");
        best[1] = best[1].min((cpu_s() - t) / ROWS as f64);
        // The five topics interleaved, as the live recorder drains them (blocks of 32).
        let t = cpu_s();
        let mut tr = TopicRecorder::<TruthSample>::create(&dir, Topic::TRUTH, Format::Csv, Start::FromFirst)
            .expect("creates");
        let mut nv = TopicRecorder::<NavSample>::create(&dir, Topic::NAV, Format::Csv, Start::FromFirst)
            .expect("creates");
        let mut im = [Topic::IMU_IDEAL, Topic::IMU_RAW, Topic::IMU_CLEAN].map(|topic| {
            TopicRecorder::<ImuSample>::create(&dir, topic, Format::Csv, Start::FromFirst).expect("creates")
        });
        for b in (0..ROWS as usize).step_by(32) {
            let e = (b + 32).min(ROWS as usize);
            for s in &truth[b..e] {
                black_box(tr.push(s).expect("writes"));
            }
            for (rec, rows) in im.iter_mut().zip(&imus) {
                for s in &rows[b..e] {
                    black_box(rec.push(s).expect("writes"));
                }
            }
            for s in &nav[b..e] {
                black_box(nv.push(s).expect("writes"));
            }
        }
        tr.finish().expect("flushes");
        nv.finish().expect("flushes");
        for rec in im {
            rec.finish().expect("flushes");
        }
        best[2] = best[2].min((cpu_s() - t) / (5 * ROWS) as f64);
    }
    std::fs::remove_dir_all(&dir).expect("removes its folder");
    println!("  truth (state row, 11 columns): {:.0} ns/row", best[0] * 1e9);
    println!("  imu/raw (IMU row, 9 columns): {:.0} ns/row", best[1] * 1e9);
    println!("  five topics interleaved: {:.0} ns/row", best[2] * 1e9);
}
