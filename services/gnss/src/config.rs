//! The `[gnss]` table: as written ([`GnssSpec`], units in every key) and validated into SI
//! ([`GnssConfig`]); presets are files of the same keys (`services/gnss/presets/NAME.toml`) read
//! like a user's, and `preset = "NAME"` starts from one that the other keys override.
//!
//! ```toml
//! [gnss]
//! preset = "single-point"      # single-point | sbas | rtk | vision (none: a perfect receiver)
//! rate_hz = 1.0                # fixes per second; the IMU rate must be a whole multiple
//! quality = "single-point"     # the fix quality code the samples carry
//! satellites = 8
//! sigma_h_m = 1.0              # white position noise, per horizontal axis, 1σ
//! sigma_v_m = 2.0              #   and vertical
//! markov_sigma_h_m = 1.1       # first-order Gauss–Markov position error, σ and τ
//! markov_sigma_v_m = 2.2
//! markov_tau_s = 100.0
//! velocity = true              # whether fixes carry a velocity
//! vel_sigma_h_m_s = 0.05       # white velocity noise, 1σ
//! vel_sigma_v_m_s = 0.1
//! lever_arm_m = [1.0, 0.0, -0.8]   # antenna position from the IMU, body axes (x fwd, z down)
//! latency_s = 0.1              # a fix valid at t is published with the truth sample of t + latency
//! dropout_probability = 0.0    # each fix lost with this probability
//!
//! [[gnss.outage]]              # no fix with a valid time in [start_s, start_s + duration_s)
//! start_s = 300.0
//! duration_s = 60.0
//! ```
//!
//! Every error names the file, line, column and key (`gnss.sigma_h_m`).

use serde::Deserialize;
use strapsim_config::{ConfigError, Source, Value};
use strapsim_protocol::fix;

/// The fix quality a receiver reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Quality {
    #[default]
    SinglePoint,
    Sbas,
    Rtk,
    Vision,
}

impl Quality {
    /// The wire code ([`strapsim_protocol::fix`]).
    pub fn code(self) -> u32 {
        match self {
            Quality::SinglePoint => fix::SINGLE_POINT,
            Quality::Sbas => fix::SBAS,
            Quality::Rtk => fix::RTK,
            Quality::Vision => fix::VISION,
        }
    }
}

/// One `[[gnss.outage]]` window as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutageSpec {
    pub start_s: Value<f64>,
    pub duration_s: Value<f64>,
}

/// The `[gnss]` table as written (every key optional).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GnssSpec {
    pub preset: Option<Value<String>>,
    pub quality: Option<Value<Quality>>,
    pub rate_hz: Option<Value<f64>>,
    pub satellites: Option<Value<i64>>,
    pub sigma_h_m: Option<Value<f64>>,
    pub sigma_v_m: Option<Value<f64>>,
    pub markov_sigma_h_m: Option<Value<f64>>,
    pub markov_sigma_v_m: Option<Value<f64>>,
    pub markov_tau_s: Option<Value<f64>>,
    pub velocity: Option<Value<bool>>,
    pub vel_sigma_h_m_s: Option<Value<f64>>,
    pub vel_sigma_v_m_s: Option<Value<f64>>,
    pub lever_arm_m: Option<Value<[f64; 3]>>,
    pub latency_s: Option<Value<f64>>,
    pub dropout_probability: Option<Value<f64>>,
    pub outage: Option<Vec<OutageSpec>>,
}

/// A window without fixes, s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outage {
    pub start_s: f64,
    pub duration_s: f64,
}

impl Outage {
    /// Whether a fix valid at `t_s` falls inside.
    pub fn contains(&self, t_s: f64) -> bool {
        t_s >= self.start_s && t_s < self.start_s + self.duration_s
    }
}

/// The validated receiver model, SI. `GnssConfig::default()` is a perfect receiver at 1 Hz.
#[derive(Debug, Clone, PartialEq)]
pub struct GnssConfig {
    pub quality: Quality,
    pub rate_hz: f64,
    pub satellites: u32,
    /// White position noise σ: per horizontal axis and vertical, m.
    pub sigma_h_m: f64,
    pub sigma_v_m: f64,
    /// Gauss–Markov position error σ (horizontal, vertical), m, and its τ, s.
    pub markov_sigma_h_m: f64,
    pub markov_sigma_v_m: f64,
    pub markov_tau_s: f64,
    pub velocity: bool,
    pub vel_sigma_h_m_s: f64,
    pub vel_sigma_v_m_s: f64,
    /// Antenna position from the IMU reference point, body axes, m.
    pub lever_arm_m: [f64; 3],
    pub latency_s: f64,
    pub dropout_probability: f64,
    pub outages: Vec<Outage>,
}

impl Default for GnssConfig {
    fn default() -> Self {
        GnssConfig {
            quality: Quality::SinglePoint,
            rate_hz: 1.0,
            satellites: 8,
            sigma_h_m: 0.0,
            sigma_v_m: 0.0,
            markov_sigma_h_m: 0.0,
            markov_sigma_v_m: 0.0,
            markov_tau_s: 0.0,
            velocity: true,
            vel_sigma_h_m_s: 0.0,
            vel_sigma_v_m_s: 0.0,
            lever_arm_m: [0.0; 3],
            latency_s: 0.0,
            dropout_probability: 0.0,
            outages: Vec::new(),
        }
    }
}

/// A built-in receiver preset.
#[derive(Debug, Clone, Copy)]
pub struct Preset {
    pub name: &'static str,
    /// What it models, in a few words.
    pub about: &'static str,
    /// Its numbers (and, in comments, their sources) as a `[gnss]` file.
    pub toml: &'static str,
}

/// The presets; their sources are in each file's comments (`strapsim gnss --help` lists them).
pub const PRESETS: [Preset; 4] = [
    Preset {
        name: "single-point",
        about: "autonomous GNSS, 1 Hz, ~1.5 m / 3 m 1σ, correlated",
        toml: include_str!("../presets/single-point.toml"),
    },
    Preset {
        name: "sbas",
        about: "SBAS-corrected GNSS, 1 Hz, ~0.5 m / 0.8 m 1σ",
        toml: include_str!("../presets/sbas.toml"),
    },
    Preset {
        name: "rtk",
        about: "RTK fixed, 5 Hz, ~2 cm / 3 cm 1σ",
        toml: include_str!("../presets/rtk.toml"),
    },
    Preset {
        name: "vision",
        about: "vision position fixes, 10 Hz, 0.1 m white, no velocity",
        toml: include_str!("../presets/vision.toml"),
    },
];

/// The preset called `name`.
pub fn find_preset(name: &str) -> Option<&'static Preset> {
    PRESETS.iter().find(|p| p.name == name)
}

/// The message for an unknown preset name.
pub fn unknown_preset(name: &str) -> String {
    let names: Vec<&str> = PRESETS.iter().map(|p| p.name).collect();
    format!("unknown GNSS preset `{name}`: expected one of {}", names.join(", "))
}

impl GnssConfig {
    /// Validates `spec`, parsed from `src`; `table` is its key path (`"gnss"` in a scenario, `""`
    /// for a file of its own): errors name `gnss.sigma_h_m`.
    pub fn from_spec(src: &Source<'_>, spec: &GnssSpec, table: &str) -> Result<GnssConfig, ConfigError> {
        let prefix = if table.is_empty() { String::new() } else { format!("{table}.") };
        let mut cfg = match &spec.preset {
            None => GnssConfig::default(),
            Some(name) => GnssConfig::preset(name.get_ref())
                .ok_or_else(|| src.error(name, format!("{prefix}preset"), unknown_preset(name.get_ref())))?,
        };
        cfg.apply(src, spec, &prefix)?;
        Ok(cfg)
    }

    /// Parses and validates a `[gnss]`-style file of its own.
    pub fn parse(file: &str, text: &str) -> Result<GnssConfig, ConfigError> {
        let src = Source::new(file, text);
        let spec: GnssSpec = src.parse()?;
        Self::from_spec(&src, &spec, "")
    }

    /// A preset by name.
    pub fn preset(name: &str) -> Option<GnssConfig> {
        let p = find_preset(name)?;
        let src = Source::new(p.name, p.toml);
        let spec: GnssSpec = src.parse().expect("presets parse (tested)");
        let mut cfg = GnssConfig::default();
        cfg.apply(&src, &spec, "").expect("presets are valid (tested)");
        Some(cfg)
    }

    /// The reported 1σ of the position error along N, E, D, m: white and correlated parts.
    pub fn position_sigma_ned_m(&self) -> [f64; 3] {
        let h = self.sigma_h_m.hypot(self.markov_sigma_h_m);
        [h, h, self.sigma_v_m.hypot(self.markov_sigma_v_m)]
    }

    /// The reported 1σ of the velocity error, m/s.
    pub fn velocity_sigma_ned_m_s(&self) -> [f64; 3] {
        [self.vel_sigma_h_m_s, self.vel_sigma_h_m_s, self.vel_sigma_v_m_s]
    }

    /// Overrides every key `spec` gives, validated.
    fn apply(&mut self, src: &Source<'_>, spec: &GnssSpec, prefix: &str) -> Result<(), ConfigError> {
        let key = |k: &str| format!("{prefix}{k}");
        let nonneg = |v: &Option<Value<f64>>, k: &str, out: &mut f64| -> Result<(), ConfigError> {
            if let Some(v) = v {
                *out = src.non_negative(v, key(k))?;
            }
            Ok(())
        };
        if let Some(q) = &spec.quality {
            self.quality = *q.get_ref();
        }
        if let Some(r) = &spec.rate_hz {
            self.rate_hz =
                src.check(r, key("rate_hz"), "a rate in (0, 100] Hz", |x| x > 0.0 && x <= 100.0)?;
        }
        if let Some(n) = &spec.satellites {
            let v = *n.get_ref();
            if !(0..=255).contains(&v) {
                return Err(src.error(n, key("satellites"), format!("expected 0..=255, found {v}")));
            }
            self.satellites = v as u32;
        }
        nonneg(&spec.sigma_h_m, "sigma_h_m", &mut self.sigma_h_m)?;
        nonneg(&spec.sigma_v_m, "sigma_v_m", &mut self.sigma_v_m)?;
        nonneg(&spec.markov_sigma_h_m, "markov_sigma_h_m", &mut self.markov_sigma_h_m)?;
        nonneg(&spec.markov_sigma_v_m, "markov_sigma_v_m", &mut self.markov_sigma_v_m)?;
        if let Some(t) = &spec.markov_tau_s {
            self.markov_tau_s = src.positive(t, key("markov_tau_s"))?;
        }
        if (self.markov_sigma_h_m > 0.0 || self.markov_sigma_v_m > 0.0) && self.markov_tau_s <= 0.0 {
            let at = spec.markov_sigma_h_m.as_ref().or(spec.markov_sigma_v_m.as_ref());
            let pos = at.map_or(0, |v| v.span().start);
            return Err(src.error_at(
                pos,
                key("markov_tau_s"),
                "a Gauss–Markov position error needs markov_tau_s > 0",
            ));
        }
        if let Some(v) = &spec.velocity {
            self.velocity = *v.get_ref();
        }
        nonneg(&spec.vel_sigma_h_m_s, "vel_sigma_h_m_s", &mut self.vel_sigma_h_m_s)?;
        nonneg(&spec.vel_sigma_v_m_s, "vel_sigma_v_m_s", &mut self.vel_sigma_v_m_s)?;
        if let Some(l) = &spec.lever_arm_m {
            self.lever_arm_m = src.finite3(l, key("lever_arm_m"))?;
            if self.lever_arm_m.iter().any(|x| x.abs() > 100.0) {
                return Err(src.error(l, key("lever_arm_m"), "expected components within ±100 m"));
            }
        }
        if let Some(l) = &spec.latency_s {
            self.latency_s =
                src.check(l, key("latency_s"), "a latency in [0, 10] s", |x| (0.0..=10.0).contains(&x))?;
        }
        if let Some(p) = &spec.dropout_probability {
            self.dropout_probability =
                src.check(p, key("dropout_probability"), "a probability in [0, 1]", |x| {
                    (0.0..=1.0).contains(&x)
                })?;
        }
        if let Some(outages) = &spec.outage {
            self.outages.clear();
            for (i, o) in outages.iter().enumerate() {
                let k = |f: &str| format!("{prefix}outage[{i}].{f}");
                let start_s = src.non_negative(&o.start_s, k("start_s"))?;
                let duration_s = src.positive(&o.duration_s, k("duration_s"))?;
                self.outages.push(Outage { start_s, duration_s });
            }
        }
        Ok(())
    }

    /// Whether a fix valid at `t_s` is inside an outage.
    pub fn in_outage(&self, t_s: f64) -> bool {
        self.outages.iter().any(|o| o.contains(t_s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_parses_and_validates() {
        for p in PRESETS {
            let c = GnssConfig::preset(p.name).unwrap();
            assert!(c.rate_hz >= 1.0 && c.rate_hz <= 20.0, "{}", p.name);
            assert_eq!(GnssConfig::parse(p.name, p.toml).unwrap(), c);
        }
        let sp = GnssConfig::preset("single-point").unwrap();
        let s = sp.position_sigma_ned_m();
        assert!((s[0] - 1.5).abs() < 0.05 && (s[2] - 3.0).abs() < 0.05, "{s:?}");
        assert!(!GnssConfig::preset("vision").unwrap().velocity);
        let rtk = GnssConfig::preset("rtk").unwrap().position_sigma_ned_m();
        assert!(rtk[0] < 0.02 && rtk[2] < 0.04);
    }

    #[test]
    fn keys_override_the_preset() {
        let text = "preset = \"single-point\"\nlatency_s = 0.1\n[[outage]]\nstart_s = 300\nduration_s = 60\n";
        let c = GnssConfig::parse("g.toml", text).unwrap();
        assert_eq!((c.latency_s, c.sigma_h_m), (0.1, 1.0));
        assert_eq!(c.outages, [Outage { start_s: 300.0, duration_s: 60.0 }]);
        assert!(c.in_outage(300.0) && c.in_outage(359.99) && !c.in_outage(360.0));
    }

    #[test]
    fn errors_name_file_line_column_and_key() {
        let cases = [
            ("sigma_h_m = -1\n", "g.toml:1:13: sigma_h_m: expected a finite number ≥ 0, found -1"),
            ("rate_hz = 0\n", "g.toml:1:11: rate_hz: expected a rate in (0, 100] Hz, found 0"),
            (
                "preset = \"gps\"\n",
                "g.toml:1:10: preset: unknown GNSS preset `gps`: expected one of single-point, sbas, rtk, vision",
            ),
            (
                "markov_sigma_h_m = 1\n",
                "g.toml:1:20: markov_tau_s: a Gauss–Markov position error needs markov_tau_s > 0",
            ),
            (
                "[[outage]]\nstart_s = 1\nduration_s = 0\n",
                "g.toml:3:14: outage[0].duration_s: expected a finite number > 0, found 0",
            ),
            ("latency_s = 11\n", "g.toml:1:13: latency_s: expected a latency in [0, 10] s, found 11"),
            (
                "dropout_probability = 2\n",
                "g.toml:1:23: dropout_probability: expected a probability in [0, 1], found 2",
            ),
            (
                "quality = \"dgps\"\n",
                "g.toml:1:11: quality: unknown variant `dgps`, expected one of `single-point`, `sbas`, `rtk`, `vision`",
            ),
            ("rate = 1\n", "g.toml:1:1: rate: unknown field `rate`"),
        ];
        for (text, want) in cases {
            let e = GnssConfig::parse("g.toml", text).unwrap_err().to_string();
            assert!(e.starts_with(want), "{text:?}:\n  got  {e}\n  want {want}");
        }
    }
}
