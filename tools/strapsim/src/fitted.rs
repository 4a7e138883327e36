//! `strapsim truth --from-csv`: a recorded trajectory read, checked, interpolated
//! (strapsim-truth's `fitted`), and written as truth and ideal IMU files.

use std::path::Path;

use anyhow::{Context, Result, bail};
use strapsim_nav::frame::{Attitude, Euler};
use strapsim_protocol::csv::{CsvReader, CsvWriter, STATE_HEADER, StateRow, parse_finite};
use strapsim_protocol::{ImuSample, ns_to_s, s_to_ns};
use strapsim_truth::{Fit, FittedGenerator, Knot};

use crate::cmd::truth::TruthArgs;

/// An interval longer than this many median intervals is a gap.
const GAP_FACTOR: f64 = 1.5;

/// What `strapsim truth --help` says about `--from-csv`.
pub const FROM_CSV_HELP: &str = "\
RECORDED TRAJECTORIES (--from-csv FILE|DIR; the ideal IMU at --rate, default 100 Hz):
    protocol truth CSV  what `strapsim truth` writes (`seq,time_s,lat_deg,...,yaw_deg`): position,
                        NED velocity and attitude; any rate >= 1 Hz
    a table with named columns, in any order (other columns are ignored):
                        time_s, lat_deg, lon_deg, alt_m, roll_deg, pitch_deg, yaw_deg
                        (velocity then comes from the position fit), or gnss-ins-sim's names:
                        `time (sec)`, `ref_pos_lat (deg)`, `ref_pos_lon (deg)`, `ref_pos_alt (m)`,
                        `ref_Roll (deg)`, `ref_Pitch (deg)`, `ref_Yaw (deg)`
    a gnss-ins-sim results folder (ref_frame = 0, NED): time.csv, ref_pos.csv and
                        ref_att_euler.csv joined row by row (ref_vel.csv is not read)
    Rows must be at most 1 s apart, times must increase, and no interval may exceed 1.5 x the
    median interval; errors name file:line:column.

    Position: cubic Hermite on latitude, longitude and height with the recorded velocity as the
    derivative (position and velocity consistent); attitude: cubic Hermite in the rotation
    group's tangent space with continuous body rates; IMU: the inverse mechanization of the
    fitted motion, averaged over each interval (5-point Gauss-Legendre). Times start at the
    first row's.

    It interpolates and does not smooth: noise in the recorded states is differentiated into the
    IMU (1 cm of position noise at 10 Hz is ~1 m/s^2 of specific force) - smooth noisy records
    first. Motion between rows is the interpolant's: manoeuvres shorter than the row interval are
    lost, and a plain table's velocity is only as good as the three-point derivative of its
    positions.";

/// A column of a table and the names it may have.
const COLUMNS: [(&str, &[&str]); 7] = [
    ("time_s", &["time_s", "time (sec)", "time (s)"]),
    ("lat_deg", &["lat_deg", "ref_pos_lat (deg)"]),
    ("lon_deg", &["lon_deg", "ref_pos_lon (deg)"]),
    ("alt_m", &["alt_m", "ref_pos_alt (m)"]),
    ("roll_deg", &["roll_deg", "ref_Roll (deg)"]),
    ("pitch_deg", &["pitch_deg", "ref_Pitch (deg)"]),
    ("yaw_deg", &["yaw_deg", "ref_Yaw (deg)"]),
];

/// A recorded row and where it came from.
struct Recorded {
    at: String,
    /// `file:line` of the row's position cells.
    pos_at: String,
    knot: Knot,
}

fn knot(t_s: f64, v: [f64; 6], vel_n: Option<[f64; 3]>) -> Knot {
    let att = Attitude::from_euler(Euler::from_degrees(v[3], v[4], v[5]));
    Knot {
        t_ns: s_to_ns(t_s),
        lat_rad: v[0].to_radians(),
        lon_rad: v[1].to_radians(),
        alt_m: v[2],
        vel_n,
        att,
    }
}

/// Data rows of a table: (line, cells).
type Rows<T> = Vec<(u64, Vec<T>)>;

/// The cells of a CSV file with a header line: the header's, and each data row's.
fn table(path: &Path) -> Result<(Vec<String>, Rows<String>)> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {name}"))?;
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    let Some((_, header)) = lines.next() else { bail!("{name}: empty file") };
    let header: Vec<String> = header.split(',').map(|c| c.trim().to_owned()).collect();
    let rows =
        lines.map(|(i, l)| (i as u64 + 1, l.split(',').map(|c| c.trim().to_owned()).collect())).collect();
    Ok((header, rows))
}

/// Finds the columns `wanted` (by any of their names) in `header`; their indices.
fn find_columns(name: &str, header: &[String], wanted: &[(&str, &[&str])]) -> Result<Vec<usize>> {
    wanted
        .iter()
        .map(|(what, names)| {
            header.iter().position(|h| names.contains(&h.as_str())).with_context(|| {
                format!(
                    "{name}:1: header: no {what} column (named {}); found `{}`",
                    names.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(" or "),
                    header.join(",")
                )
            })
        })
        .collect()
}

/// A number in a cell, or an error naming file:line:column.
fn number(name: &str, line: u64, cells: &[String], col: usize, what: &str) -> Result<f64> {
    let Some(cell) = cells.get(col) else {
        bail!("{name}:{line}:{}: {what}: the row has {} cells, no column {}", col + 1, cells.len(), col + 1)
    };
    parse_finite(cell).map_err(|m| anyhow::anyhow!("{name}:{line}:{}: {what}: {m}", col + 1))
}

fn read_protocol(path: &Path) -> Result<Vec<Recorded>> {
    let name = path.display().to_string();
    let mut out = Vec::new();
    let mut reader = CsvReader::<_, StateRow>::open(path)?;
    while let Some(r) = reader.next() {
        let (r, line) = (r?, reader.last_line());
        let v = [r.lat_deg, r.lon_deg, r.alt_m, r.roll_deg, r.pitch_deg, r.yaw_deg];
        let at = format!("{name}:{line}");
        out.push(Recorded { pos_at: at.clone(), at, knot: knot(r.time_s(), v, Some(r.vel_ned_m_s)) });
    }
    Ok(out)
}

fn read_table(path: &Path) -> Result<Vec<Recorded>> {
    let name = path.display().to_string();
    let (header, rows) = table(path)?;
    let cols = find_columns(&name, &header, &COLUMNS)?;
    let mut out = Vec::with_capacity(rows.len());
    for (line, cells) in &rows {
        let mut v = [0.0; 7];
        for (k, &c) in cols.iter().enumerate() {
            v[k] = number(&name, *line, cells, c, COLUMNS[k].0)?;
        }
        out.push(Recorded {
            at: format!("{name}:{line}:{}", cols[0] + 1),
            pos_at: format!("{name}:{line}"),
            knot: knot(v[0], [v[1], v[2], v[3], v[4], v[5], v[6]], None),
        });
    }
    Ok(out)
}

/// A gnss-ins-sim results folder: time.csv, ref_pos.csv, ref_att_euler.csv, row by row.
fn read_gnss_ins_sim(dir: &Path) -> Result<Vec<Recorded>> {
    let part = |file: &str, wanted: &[(&str, &[&str])]| -> Result<(String, Rows<f64>)> {
        let path = dir.join(file);
        let name = path.display().to_string();
        let (header, rows) = table(&path)?;
        let cols = find_columns(&name, &header, wanted)?;
        let mut out = Vec::with_capacity(rows.len());
        for (line, cells) in rows {
            let v = cols
                .iter()
                .zip(wanted)
                .map(|(&c, (what, _))| number(&name, line, &cells, c, what))
                .collect::<Result<Vec<f64>>>()?;
            out.push((line, v));
        }
        Ok((name, out))
    };
    let (tname, time) = part("time.csv", &COLUMNS[..1])?;
    let (pname, pos) = part("ref_pos.csv", &COLUMNS[1..4])?;
    let (aname, att) = part("ref_att_euler.csv", &COLUMNS[4..])?;
    for (name, n) in [(&pname, pos.len()), (&aname, att.len())] {
        if n != time.len() {
            bail!(
                "{name}: {n} rows, {tname} has {}: the files of one result must have one row per time",
                time.len()
            );
        }
    }
    Ok(time
        .iter()
        .zip(&pos)
        .zip(&att)
        .map(|(((line, t), (pline, p)), (_, a))| Recorded {
            at: format!("{tname}:{line}:1"),
            pos_at: format!("{pname}:{pline}"),
            knot: knot(t[0], [p[0], p[1], p[2], a[0], a[1], a[2]], None),
        })
        .collect())
}

/// Reads a recorded trajectory in any of its layouts and checks its time base.
pub fn read(path: &Path) -> Result<Vec<Knot>> {
    let rows = if path.is_dir() {
        read_gnss_ins_sim(path)?
    } else {
        let name = path.display().to_string();
        let text = std::fs::read(path).with_context(|| format!("cannot read {name}"))?;
        let first = text.split(|&b| b == b'\n').next().unwrap_or(&[]);
        if String::from_utf8_lossy(first).trim_end() == STATE_HEADER {
            read_protocol(path)?
        } else {
            read_table(path)?
        }
    };
    if rows.len() < 2 {
        bail!("{}: {} row(s): a trajectory needs at least two", path.display(), rows.len());
    }
    // The domain of a generated trajectory (strapsim_truth::MAX_LAT_DEG, the initial height's range).
    for r in &rows {
        let (lat_deg, alt_m) = (r.knot.lat_rad.to_degrees(), r.knot.alt_m);
        let lat_max = strapsim_truth::MAX_LAT_DEG;
        if !(-lat_max..=lat_max).contains(&lat_deg) {
            bail!(
                "{}: lat_deg: expected a latitude within ±{lat_max}° (the navigation frame is singular at the poles), found {lat_deg}",
                r.pos_at
            );
        }
        if !strapsim_truth::HEIGHT_M.contains(&alt_m) {
            bail!("{}: alt_m: expected a height in [-1000, 100000] m, found {alt_m}", r.pos_at);
        }
    }
    let dts: Vec<i64> = rows.windows(2).map(|w| w[1].knot.t_ns - w[0].knot.t_ns).collect();
    for (w, dt) in rows.windows(2).zip(&dts) {
        if *dt <= 0 {
            bail!(
                "{}: time_s: time must increase from row to row: {} s follows {} s",
                w[1].at,
                ns_to_s(w[1].knot.t_ns),
                ns_to_s(w[0].knot.t_ns)
            );
        }
    }
    let mut sorted = dts.clone();
    sorted.sort_unstable();
    let median = sorted[sorted.len() / 2];
    if median > 1_000_000_000 {
        bail!(
            "{}: the rows are {} s apart (median): a recorded trajectory needs at least 1 Hz",
            path.display(),
            ns_to_s(median)
        );
    }
    for (w, dt) in rows.windows(2).zip(&dts) {
        if *dt as f64 > GAP_FACTOR * median as f64 {
            bail!(
                "{}: time_s: gap: {} s from {} s to {} s, more than {GAP_FACTOR} x the median interval {} s",
                w[1].at,
                ns_to_s(*dt),
                ns_to_s(w[0].knot.t_ns),
                ns_to_s(w[1].knot.t_ns),
                ns_to_s(median)
            );
        }
    }
    Ok(rows.into_iter().map(|r| r.knot).collect())
}

pub fn run(csv: &Path, a: &TruthArgs) -> Result<()> {
    let (Some(truth_out), Some(imu_out)) = (&a.truth_out, &a.imu_out) else {
        bail!("truth --from-csv needs --truth-out and --imu-out")
    };
    if a.overrides.duration.is_some() {
        bail!("--duration: a recorded trajectory lasts as long as its record (--from-csv)");
    }
    let rate = a.overrides.rate.unwrap_or(100.0);
    if !(rate.is_finite() && (1.0..=1e6).contains(&rate)) {
        bail!("--rate: expected a rate in [1, 1e6] Hz, found {}", crate::args::num(rate));
    }
    crate::args::ensure_distinct(
        &[("the recorded trajectory", csv)],
        &[("--truth-out", truth_out), ("--imu-out", imu_out)],
    )?;
    let knots = read(csv)?;
    let fit = Fit::new(&knots).with_context(|| csv.display().to_string())?;
    let mut g = FittedGenerator::new(fit, rate);
    let mut tw = CsvWriter::create::<StateRow>(truth_out)?;
    let mut iw = CsvWriter::create::<ImuSample>(imu_out)?;
    let init = g.initial();
    tw.write(&strapsim_nav::row_from_wire(init.header.seq, init.header.sim_time_ns, &init.state))?;
    let mut n = 0u64;
    while let Some((imu, truth)) = g.step() {
        iw.write(&imu)?;
        tw.write(&strapsim_nav::row_from_wire(truth.header.seq, truth.header.sim_time_ns, &truth.state))?;
        n += 1;
    }
    tw.finish()?;
    iw.finish()?;
    note!(
        "strapsim truth: {}: {} recorded states, {n} IMU samples at {rate} Hz ({} s to {} s) -> {}, {}",
        csv.display(),
        knots.len(),
        ns_to_s(init.header.sim_time_ns),
        ns_to_s(g.time_ns(n)),
        truth_out.display(),
        imu_out.display()
    );
    Ok(())
}
