//! Agreement with PyWavelets 1.8 (and scipy for the low-pass) on the committed fixture
//! `fixtures/pywt_reference.json`, made by `fixtures/make_pywt_fixture.py`. No Python needed.

use serde_json::Value;
use strapsim_denoise::{
    Butterworth, Decomposition, Mode, Sigma, Threshold, Wavelet, WaveletDenoiser, dwt, dwt_max_level, idwt,
    wavedec, waverec,
};

/// The largest difference allowed from PyWavelets' coefficients and reconstructions.
const TOL: f64 = 1e-9;

fn fixture() -> Value {
    let text = include_str!("fixtures/pywt_reference.json");
    serde_json::from_str(text).expect("the fixture is valid JSON")
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array().expect("an array").iter().map(|x| x.as_f64().expect("a number")).collect()
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len(), "lengths differ");
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

fn mode(v: &Value) -> Mode {
    v.as_str().unwrap().parse().unwrap()
}

#[test]
fn all_four_filters_of_db1_to_db20_equal_pywavelets_bit_for_bit() {
    let f = fixture();
    for order in 1..=20 {
        let w = Wavelet::daubechies(order).unwrap();
        let p = &f["filters"][w.name()];
        assert_eq!(w.dec_lo(), floats(&p["dec_lo"]), "{w} dec_lo");
        assert_eq!(w.dec_hi(), floats(&p["dec_hi"]), "{w} dec_hi");
        assert_eq!(w.rec_lo(), floats(&p["rec_lo"]), "{w} rec_lo");
        assert_eq!(w.rec_hi(), floats(&p["rec_hi"]), "{w} rec_hi");
    }
}

#[test]
fn max_level_equals_pywavelets_dwt_max_level() {
    for row in fixture()["max_level"].as_array().unwrap() {
        let r: Vec<usize> = row.as_array().unwrap().iter().map(|v| v.as_u64().unwrap() as usize).collect();
        assert_eq!(dwt_max_level(r[0], r[1]), r[2], "n = {}, filter length {}", r[0], r[1]);
    }
}

#[test]
fn single_levels_of_signals_shorter_than_the_filter_match_pywavelets() {
    let mut worst: f64 = 0.0;
    for c in fixture()["short"].as_array().unwrap() {
        let w = Wavelet::from_name(c["wavelet"].as_str().unwrap()).unwrap();
        let m = mode(&c["mode"]);
        let x = floats(&c["x"]);
        let (ca, cd) = dwt(&x, &w, m).unwrap();
        let what = format!("{w} {m} n={}", x.len());
        worst = worst.max(max_diff(&ca, &floats(&c["ca"])));
        worst = worst.max(max_diff(&cd, &floats(&c["cd"])));
        worst = worst.max(max_diff(&idwt(&ca, Some(&cd), &w, m).unwrap(), &floats(&c["idwt"])));
        worst = worst.max(max_diff(&idwt(&ca, None, &w, m).unwrap(), &floats(&c["idwt_approx"])));
        assert!(worst <= TOL, "{what}: {worst:e}");
    }
    eprintln!("short signals: max |diff| vs pywt = {worst:e}");
}

#[test]
fn wavedec_waverec_and_thresholded_reconstructions_match_pywavelets_within_1e_9() {
    let f = fixture();
    let mut cases = 0;
    for c in f["cases"].as_array().unwrap() {
        let w = Wavelet::from_name(c["wavelet"].as_str().unwrap()).unwrap();
        let level = c["level"].as_u64().unwrap() as usize;
        let m = mode(&c["mode"]);
        let x = floats(&f["signals"][c["signal"].as_str().unwrap()]);
        let what = format!("{w} level {level} {m} n={}", x.len());
        let mut worst: f64 = 0.0;

        let dec = wavedec(&x, &w, m, Some(level)).unwrap();
        let want: Vec<Vec<f64>> = c["coeffs"].as_array().unwrap().iter().map(floats).collect();
        let got = dec.to_pywt_order();
        assert_eq!(got.len(), want.len(), "{what}");
        for (g, p) in got.iter().zip(&want) {
            worst = worst.max(max_diff(g, p));
        }
        if let Some(p) = c.get("waverec") {
            // pywt returns n + 1 samples for odd n; so does waverec here.
            worst = worst.max(max_diff(&waverec(&dec, &w, m).unwrap(), &floats(p)));
        }
        // The same reconstruction from pywt's own coefficients.
        let theirs =
            Decomposition { approx: want[0].clone(), details: want[1..].iter().rev().cloned().collect() };
        if let Some(p) = c.get("waverec") {
            worst = worst.max(max_diff(&waverec(&theirs, &w, m).unwrap(), &floats(p)));
        }

        let mut den = WaveletDenoiser {
            wavelet: w.clone(),
            level: Some(level),
            mode: m,
            threshold: Threshold::Approx,
            sigma: Sigma::Finest,
        };
        let approx = floats(&c["approx"]);
        worst = worst.max(max_diff(&den.denoise(&x).unwrap(), &approx[..x.len()]));

        den.threshold = Threshold::Soft;
        let lambda = c["lambda"].as_f64().unwrap();
        let ours = den.thresholds(&x).unwrap();
        assert!(ours.iter().all(|l| (l - lambda).abs() <= 1e-12 * lambda), "{what}: λ {ours:?} vs {lambda}");
        let soft = floats(&c["soft"]);
        worst = worst.max(max_diff(&den.denoise(&x).unwrap(), &soft[..x.len()]));

        if let Some(p) = c.get("hard") {
            den.threshold = Threshold::Hard;
            let hard = floats(p);
            worst = worst.max(max_diff(&den.denoise(&x).unwrap(), &hard[..x.len()]));
            den.threshold = Threshold::Soft;
            den.sigma = Sigma::PerLevel;
            let want_l = floats(&c["lambda_per_level"]);
            let ours = den.thresholds(&x).unwrap();
            assert!(
                max_diff(&ours, &want_l) <= 1e-12 * want_l[0],
                "{what}: per-level λ {ours:?} vs {want_l:?}"
            );
            let soft = floats(&c["soft_per_level"]);
            worst = worst.max(max_diff(&den.denoise(&x).unwrap(), &soft[..x.len()]));
        }
        assert!(worst <= TOL, "{what}: max |diff| vs pywt = {worst:e}");
        eprintln!("{what}: max |diff| vs pywt = {worst:e}");
        cases += 1;
    }
    assert_eq!(cases, 12, "db4 L3 and db8 L4, two modes, three signals");
}

#[test]
fn butterworth_zero_phase_and_causal_outputs_match_scipy() {
    let f = fixture();
    for c in f["lowpass"].as_array().unwrap() {
        let x = floats(&f["signals"][c["signal"].as_str().unwrap()]);
        let order = c["order"].as_u64().unwrap() as usize;
        let b = Butterworth::new(order, c["cutoff_hz"].as_f64().unwrap(), c["rate_hz"].as_f64().unwrap())
            .unwrap();
        let zero_phase = max_diff(&b.filtfilt(&x).unwrap(), &floats(&c["filtfilt"]));
        let causal = max_diff(&b.filter(&x), &floats(&c["causal"]));
        eprintln!("Butterworth order {order}: sosfiltfilt {zero_phase:e}, sosfilt {causal:e}");
        assert!(zero_phase <= TOL && causal <= TOL, "order {order}: {zero_phase:e} {causal:e}");
    }
}
