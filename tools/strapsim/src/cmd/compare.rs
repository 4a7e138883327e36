//! `strapsim compare`: error metrics of a nav CSV (`nav.csv`, `nav_aided.csv`, or a receiver's
//! `gnss.csv`) against a truth CSV (SPEC §8), over the whole run or a time window.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use strapsim_analysis::metrics::{Comparison, compare};
use strapsim_gnss::receiver::offset;
use strapsim_nav::earth::EarthFrame;
use strapsim_nav::{Body, Ned, State, Vec3};
use strapsim_protocol::GnssSample;
use strapsim_protocol::csv::{GNSS_HEADER, StateRow, read_all};

use crate::report::{CompareReport, comparison_text};

#[derive(Debug, Args)]
#[command(after_long_help = "\
A GNSS file (the `gnss` layout) is compared fix by fix at the fixes' valid times, against the
truth moved to the antenna by --lever-arm-m (its velocity by ω_nb × l, ω from the truth rows);
attitude errors are then zero (fixes have none). --from, --to and --exclude select rows by
time_s, e.g. --exclude 300,360 for the errors outside an outage.")]
pub struct CompareArgs {
    pub nav: PathBuf,
    pub truth: PathBuf,
    /// Print JSON (schema `strapsim.compare/1`, see README).
    #[arg(long)]
    pub json: bool,
    /// Only rows at or after this time, s.
    #[arg(long, value_name = "S")]
    pub from: Option<f64>,
    /// Only rows at or before this time, s.
    #[arg(long, value_name = "S")]
    pub to: Option<f64>,
    /// Leave out the rows in [START, END), s (repeatable).
    #[arg(long, value_name = "START,END", value_parser = parse_window)]
    pub exclude: Vec<(f64, f64)>,
    /// Antenna position from the IMU, body axes, m (GNSS files).
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true)]
    pub lever_arm_m: Option<[f64; 3]>,
}

fn parse_vec3(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>().map_err(|_| format!("expected a number, found `{x}`")))
        .collect::<Result<_, _>>()?;
    match v[..] {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok([x, y, z]),
        _ => Err(format!("expected three finite numbers X,Y,Z, found `{s}`")),
    }
}

fn parse_window(s: &str) -> Result<(f64, f64), String> {
    let (a, b) = s.split_once(',').ok_or_else(|| format!("expected START,END in s, found `{s}`"))?;
    let p = |x: &str| x.trim().parse::<f64>().map_err(|_| format!("expected a number, found `{x}`"));
    let (a, b) = (p(a)?, p(b)?);
    if !(a.is_finite() && b.is_finite() && a < b) {
        return Err(format!("expected START < END, found {a},{b}"));
    }
    Ok((a, b))
}

fn is_gnss_file(path: &Path) -> Result<bool> {
    use std::io::BufRead;
    let f = std::fs::File::open(path).with_context(|| format!("cannot open {}", path.display()))?;
    let mut line = String::new();
    std::io::BufReader::new(f).read_line(&mut line)?;
    Ok(line.trim_end() == GNSS_HEADER)
}

/// The fixes of a GNSS file as rows, each with its truth moved to the antenna.
fn fix_rows(path: &Path, truth: &[StateRow], lever: [f64; 3]) -> Result<(Vec<StateRow>, Vec<StateRow>)> {
    let fixes: Vec<GnssSample> = read_all(path)?;
    let l_b = Vec3::<Body>::from_array(lever);
    let (mut est, mut tru) = (Vec::new(), Vec::new());
    for f in fixes.iter().filter(|f| f.has_position()) {
        let Ok(k) = truth.binary_search_by_key(&f.valid_time_ns, |r| r.sim_time_ns) else { continue };
        let s = State::from_row(&truth[k]);
        let e = EarthFrame::at(s.pos.lat_rad, s.pos.alt_m);
        let (lat, lon, alt) = offset(s.pos.lat_rad, s.pos.lon_rad, s.pos.alt_m, &e, s.att * l_b);
        let omega = match k.checked_sub(1) {
            Some(j) => {
                let prev = State::from_row(&truth[j]);
                let dt = (truth[k].sim_time_ns - truth[j].sim_time_ns) as f64 / 1e9;
                Vec3::<Body>::from_vector((prev.att.inverse() * s.att).quaternion().scaled_axis() / dt)
            }
            None => Vec3::zero(),
        };
        let v_a: Vec3<Ned> = s.vel_n + s.att * omega.cross(&l_b);
        let antenna = StateRow {
            lat_deg: lat.to_degrees(),
            lon_deg: lon.to_degrees(),
            alt_m: alt,
            vel_ned_m_s: v_a.to_array(),
            ..truth[k]
        };
        let vel = if f.has_velocity() { f.vel_ned_m_s } else { antenna.vel_ned_m_s };
        est.push(StateRow {
            seq: f.header.seq,
            lat_deg: f.lat_rad.to_degrees(),
            lon_deg: f.lon_rad.to_degrees(),
            alt_m: f.alt_m,
            vel_ned_m_s: vel,
            ..antenna
        });
        tru.push(antenna);
    }
    Ok((est, tru))
}

pub fn run(a: &CompareArgs) -> Result<()> {
    let mut tru: Vec<StateRow> = read_all(&a.truth)?;
    let mut est: Vec<StateRow> = if is_gnss_file(&a.nav)? {
        let (est, antenna) = fix_rows(&a.nav, &tru, a.lever_arm_m.unwrap_or([0.0; 3]))?;
        tru = antenna;
        est
    } else {
        read_all(&a.nav)?
    };
    let keep = |r: &StateRow| {
        let t = r.time_s();
        a.from.is_none_or(|f| t >= f)
            && a.to.is_none_or(|e| t <= e)
            && !a.exclude.iter().any(|&(s, e)| t >= s && t < e)
    };
    est.retain(keep);
    tru.retain(keep);
    let c = compare(&est, &tru);
    if c.rows_matched == 0 {
        bail!(
            "{} and {} have no row with the same time_s (in the window)",
            a.nav.display(),
            a.truth.display()
        );
    }
    if a.json {
        outln!("{}", serde_json::to_string_pretty(&CompareReport::new(&c, &a.nav, &a.truth))?);
    } else {
        out!("{}", text_with_mse(&c, &a.nav.display().to_string(), &a.truth.display().to_string()));
    }
    Ok(())
}

/// The metric table of `run` with an MSE column in front, as the chapter's table 3.6 leads
/// with it (MSE in the squared unit of the quantity); the other columns as `run` prints them.
fn text_with_mse(c: &Comparison, nav: &str, truth: &str) -> String {
    let plain = comparison_text(c, nav, truth);
    let mut out = format!(
        "{}\n{:<14} {:>12} {:>12} {:>12} {:>12} {:>12} {:>12}\n",
        plain.lines().next().unwrap_or_default(),
        "error",
        "mse",
        "rmse",
        "std",
        "max_abs",
        "at_s",
        "final"
    );
    for (q, s) in &c.metrics {
        out += &format!(
            "{q:<14} {:>12.4e} {:>12.4e} {:>12.4e} {:>12.4e} {:>12.2} {:>12.4e}\n",
            s.mse, s.rmse, s.std, s.max_abs, s.max_abs_time_s, s.final_error
        );
    }
    out
}
