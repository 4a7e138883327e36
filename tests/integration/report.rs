//! The run report (`report.html`, `report.md`, `report/*.svg`) and named stage instances
//! (`[ins.raw]`, a second INS on imu/raw).

use std::path::Path;

use crate::common::{TempDir, run_err, run_name, run_ok};

/// The polylines of an SVG document with at least `min` points.
fn polylines(svg: &str, min: usize) -> usize {
    let doc = roxmltree::Document::parse(svg).unwrap_or_else(|e| panic!("not XML: {e}"));
    doc.descendants()
        .filter(|n| n.has_tag_name("polyline"))
        .filter(|n| n.attribute("points").is_some_and(|p| p.split_whitespace().count() >= min))
        .count()
}

fn read(dir: &Path, f: &str) -> String {
    std::fs::read_to_string(dir.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"))
}

/// Every file of a run folder except the report's and the logs, with its bytes.
fn outputs(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file() && !p.file_name().unwrap().to_string_lossy().starts_with("report."))
        .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap()))
        .collect();
    v.sort();
    v
}

#[test]
fn a_run_ends_in_a_self_contained_report_with_data_in_every_plot() {
    let dir = TempDir::new("report-demo");
    let out = dir.path("run");
    // The whole 10 min demo at 100 Hz: the report must stay small (series are decimated).
    run_ok(&["run", "demo", "--offline", "--out", out.to_str().unwrap()]);
    let html = read(&out, "report.html");
    let md = read(&out, "report.md");
    assert!(html.len() < 3_000_000, "report.html is {} bytes", html.len());
    // (figure, data series it must draw: panels × series)
    let expected = [
        ("track", 4),
        ("position_error", 3),
        ("velocity_error", 3),
        ("attitude_error", 3),
        ("gyro", 18),
        ("accel", 18),
    ];
    for (name, series) in expected {
        let svg = read(&out, &format!("report/{name}.svg"));
        // Data lines have hundreds of points; legend keys have two.
        let n = polylines(&svg, 10);
        assert!(n >= series, "{name}.svg: {n} data lines, expected {series}");
        assert!(html.contains(svg.trim_end()), "{name}.svg is not inline in report.html");
        assert!(md.contains(&format!("](report/{name}.svg)")), "report.md does not link {name}.svg");
    }
    assert!(!out.join("report/allan.svg").exists(), "a manoeuvring flight gets no Allan plot");
    assert!(
        !html.contains("<img") && !html.contains("src=") && !html.contains("<link"),
        "external references"
    );
    // Numbers beside the pictures: the table 3.6 layout and the run table.
    for s in [
        "Latitude (deg)",
        "Longitude (deg)",
        "Altitude (m)",
        "MSE",
        "RMSE",
        "STD",
        "preset adis16465",
        "2026",
    ] {
        assert!(html.contains(s) && md.contains(s), "the report lacks `{s}`");
    }
    // `strapsim report` rewrites the same report and changes no other file.
    let before = outputs(&out);
    std::fs::remove_file(out.join("report/gyro.svg")).unwrap();
    run_ok(&["report", out.to_str().unwrap()]);
    assert_eq!(read(&out, "report.html"), html);
    assert_eq!(read(&out, "report.md"), md);
    assert!(out.join("report/gyro.svg").exists());
    assert!(outputs(&out) == before, "strapsim report changed a file of the run");
}

#[test]
fn a_static_run_long_enough_gets_the_allan_plot_of_its_raw_imu() {
    let dir = TempDir::new("report-static");
    let scenario = dir.write(
        "static.toml",
        "name = \"static\"\nimu_rate_hz = 100.0\nseed = 3\nduration_s = 300.0\n\
         [initial]\nlat_deg = 45.0\nlon_deg = 7.0\nalt_m = 200.0\n\
         [imu]\npreset = \"adis16465\"\n",
    );
    let out = dir.path("run");
    run_ok(&["run", &scenario, "--offline", "--record", "truth,imu/raw", "--out", out.to_str().unwrap()]);
    let svg = read(&out, "report/allan.svg");
    // One curve per sensor axis.
    assert!(polylines(&svg, 5) >= 6, "allan.svg has too few curves");
    let html = read(&out, "report.html");
    assert!(html.contains(svg.trim_end()) && html.contains("Allan deviation"));
    // The noise identification is printed beside it.
    assert!(html.contains("gyro_x_rad_s") && html.contains("accel_z_m_s2"));
    // Only raw samples recorded: the sensor figure has the raw traces, no error plots.
    assert!(out.join("report/gyro.svg").exists() && !out.join("report/position_error.svg").exists());
    // Shorter than 300 s: no Allan plot.
    let short = dir.path("short");
    run_ok(&["run", &scenario, "--offline", "--duration", "100", "--out", short.to_str().unwrap()]);
    assert!(!short.join("report/allan.svg").exists());
}

/// `demo` for 30 s with a second INS on the raw IMU.
fn with_raw_ins(dir: &TempDir, extra: &str) -> String {
    let demo = run_ok(&["truth", "--help"]);
    assert!(demo.contains("[ins.NAME]"), "truth --help documents [ins.NAME]");
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/demo.toml")).unwrap();
    dir.write("demo-raw.toml", &format!("{text}\n{extra}"))
}

#[test]
fn a_second_ins_on_imu_raw_runs_live_and_offline_with_identical_output() {
    let dir = TempDir::new("ins-instance");
    let scenario = with_raw_ins(&dir, "[ins.raw]\ninput = \"imu/raw\"\n");
    let (live, offline, plain) = (dir.path("live"), dir.path("offline"), dir.path("plain"));
    let d = ["--duration", "30"];
    run_ok(
        &[&["run", &scenario, "--name", &run_name("instance"), "--out", live.to_str().unwrap()][..], &d]
            .concat(),
    );
    run_ok(&[&["run", &scenario, "--offline", "--out", offline.to_str().unwrap()][..], &d].concat());
    run_ok(&[&["run", "demo", "--offline", "--out", plain.to_str().unwrap()][..], &d].concat());
    for f in ["truth.csv", "imu_raw.csv", "imu_clean.csv", "nav.csv", "nav_raw.csv"] {
        let a = std::fs::read(live.join(f)).unwrap();
        assert!(a.len() > 1000, "{f} is nearly empty");
        assert!(
            a == std::fs::read(offline.join(f)).unwrap(),
            "{f} differs between the live and the offline run"
        );
    }
    // The instance changes nothing else: nav.csv is the plain demo's.
    assert!(std::fs::read(live.join("nav.csv")).unwrap() == std::fs::read(plain.join("nav.csv")).unwrap());
    assert!(std::fs::read(live.join("nav.csv")).unwrap() != std::fs::read(live.join("nav_raw.csv")).unwrap());
    // Its own process, named after the table.
    let summary: serde_json::Value = serde_json::from_str(&read(&live, "summary.json")).unwrap();
    let names: Vec<&str> =
        summary["stages"].as_array().unwrap().iter().map(|s| s["name"].as_str().unwrap()).collect();
    assert!(names.contains(&"ins.raw") && names.contains(&"ins"), "{names:?}");
    assert!(live.join("logs/ins.raw.log").exists());
    // The report shows both side by side: table 3.6 with and without denoising.
    let md = read(&live, "report.md");
    assert!(
        md.contains("nav (ins on imu/clean): RMSE") && md.contains("nav/raw (ins.raw on imu/raw): RMSE"),
        "{md}"
    );
    assert!(polylines(&read(&live, "report/position_error.svg"), 10) >= 6);
}

#[test]
fn bad_instance_tables_are_rejected_with_their_line_and_key() {
    let dir = TempDir::new("ins-instance-bad");
    for (extra, expect) in [
        ("[ins.aided]\n", "ins.aided"),
        ("[ins.Raw]\n", "ins.Raw"),
        ("[ins.x]\ninput = \"nav\"\n", "ins.x.input"),
        ("[ins.x]\n", "ins.x.input"),
        ("[ins.raw]\ninput = \"imu/raw\"\nschem = \"rk4\"\n", "unknown field `schem`"),
        ("[ins]\nscheme = \"first-order\"\n[ins.y]\ninput = \"imu/errors\"\n", "ins.y.input"),
        ("[ins]\nscheme = \"fast\"\n", "ins.scheme: unknown variant `fast`"),
    ] {
        let scenario = with_raw_ins(&dir, extra);
        let err = run_err(&["run", &scenario, "--offline", "--duration", "1", "--out", &dir.arg("bad")]);
        assert!(err.contains(expect), "{extra:?}: {err}");
        assert!(err.contains("demo-raw.toml:"), "{extra:?}: no file:line in {err}");
    }
    // The place of a key of [ins] or [ins.NAME]: the key's line, not the first `[ins` of the
    // text (here in a comment) nor the table's header.
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/straight.toml"))
        .unwrap();
    let head = format!("# a comment naming [ins\n{text}\n[ins.raw]\ninput = \"imu/ideal\"\n");
    let line = head.lines().count() + 3;
    let scenario = dir.write("placed.toml", &format!("{head}\n[ins]\nscheme = \"fast\"\n"));
    let err = run_err(&["run", &scenario, "--offline", "--duration", "1", "--out", &dir.arg("bad")]);
    assert!(err.contains(&format!("placed.toml:{line}:10: ins.scheme: unknown variant `fast`")), "{err}");
    let scenario = dir.write("placed.toml", &format!("{head}schem = \"rk4\"\n"));
    let line = head.lines().count() + 1;
    let err = run_err(&["run", &scenario, "--offline", "--duration", "1", "--out", &dir.arg("bad")]);
    assert!(err.contains(&format!("placed.toml:{line}:1: ins.raw.schem: unknown field `schem`")), "{err}");
    let err = run_err(&["report", &dir.arg("no-such-run")]);
    assert!(err.contains("not a run folder"), "{err}");
    std::fs::create_dir_all(dir.path("empty")).unwrap();
    let err = run_err(&["report", &dir.arg("empty")]);
    assert!(err.contains("not a run folder (no summary.json"), "{err}");
}
