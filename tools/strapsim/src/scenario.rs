//! Scenarios: the TOML file that defines a run (motion, and the settings of every stage), and
//! the built-in ones embedded in the binary.
//!
//! The scenario itself owns the core keys (name, seed, rate, duration, `[initial]`,
//! `[[segment]]`); every other table belongs to the stage of the stage table that declares it
//! (`[imu]`, `[denoise]`, `[ins]`), which reads it with [`Scenario::section`]. A table nobody
//! declares is an error naming it.

use std::path::Path;

use anyhow::{Context, Result, bail};
use serde::Deserialize;
use serde::de::DeserializeOwned;
use strapsim_config::{ConfigError, Source, Value};
use strapsim_truth::{InitialSpec, SegmentSpec, Trajectory, TruthGenerator};

use crate::args::Overrides;

/// The default scenario of `strapsim run`.
pub const DEFAULT: &str = "demo";

/// Built-in scenarios: (name, TOML text).
pub const BUILTIN: [(&str, &str); 11] = [
    ("demo", include_str!("../../../scenarios/demo.toml")),
    ("straight", include_str!("../../../scenarios/straight.toml")),
    ("heading-altitude", include_str!("../../../scenarios/heading-altitude.toml")),
    ("turn180", include_str!("../../../scenarios/turn180.toml")),
    ("turn180-pitch-up", include_str!("../../../scenarios/turn180-pitch-up.toml")),
    ("aided", include_str!("../../../scenarios/aided.toml")),
    ("static", include_str!("../../../scenarios/static.toml")),
    ("chapter3-straight", include_str!("../../../scenarios/chapter3-straight.toml")),
    ("chapter3-heading-altitude", include_str!("../../../scenarios/chapter3-heading-altitude.toml")),
    ("chapter3-turn180", include_str!("../../../scenarios/chapter3-turn180.toml")),
    ("chapter3-turn180-pitch-up", include_str!("../../../scenarios/chapter3-turn180-pitch-up.toml")),
];

/// The scenario's own keys; the stages' tables are read by the stages.
const CORE_KEYS: [&str; 7] =
    ["name", "description", "seed", "imu_rate_hz", "duration_s", "initial", "segment"];

#[derive(Debug, Deserialize)]
struct CoreSpec {
    name: Option<String>,
    description: Option<String>,
    seed: Option<u64>,
    imu_rate_hz: Value<f64>,
    /// Ends the run here instead of at the end of the last segment.
    duration_s: Option<Value<f64>>,
    initial: InitialSpec,
    #[serde(default)]
    segment: Vec<Value<SegmentSpec>>,
}

/// A loaded scenario: its core validated, its stage tables kept as text for the stages.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub name: String,
    pub description: String,
    pub seed: u64,
    /// Where it came from (`builtin:demo` or the file name), for errors.
    pub origin: String,
    /// The TOML text, as written into run folders.
    pub text: String,
    pub trajectory: Trajectory,
    pub duration_s: Option<f64>,
    /// The IMU preset given on the command line (`--preset`): replaces the `preset` of the
    /// `[imu]` table, or stands for an `[imu]` table of that preset.
    pub imu_preset: Option<&'static str>,
    /// The top-level tables besides the core keys, in file order.
    tables: Vec<String>,
}

impl Scenario {
    /// A built-in name or a path to a TOML file; the core keys validated, the tables checked
    /// against the stage table (`tables`: the names every stage reads).
    pub fn load(arg: &str) -> Result<Scenario> {
        if let Some((name, text)) = BUILTIN.iter().find(|(n, _)| *n == arg) {
            return Ok(Self::parse(&format!("builtin:{name}"), text)?);
        }
        let path = Path::new(arg);
        if !path.exists() {
            let names: Vec<_> = BUILTIN.iter().map(|(n, _)| *n).collect();
            bail!("`{arg}` is neither a built-in scenario ({}) nor an existing file", names.join(", "));
        }
        let text = std::fs::read_to_string(path).with_context(|| format!("cannot read scenario {arg}"))?;
        Ok(Self::parse(arg, &text)?)
    }

    /// Parses scenario text; `origin` names it in errors.
    pub fn parse(origin: &str, text: &str) -> Result<Scenario, ConfigError> {
        let mut src = Source::new(origin, text);
        let mut known: Vec<&str> = CORE_KEYS.to_vec();
        known.extend(crate::stages::config_tables());
        src.only_top_level(&known)?;
        let tables = src
            .top_level_keys()?
            .into_iter()
            .map(|(k, _)| k)
            .filter(|k| !CORE_KEYS.contains(&k.as_str()))
            .collect();
        let spec: CoreSpec = src.parse_last()?;
        let trajectory = Trajectory::from_spec(&src, &spec.imu_rate_hz, &spec.initial, &spec.segment)?;
        let duration_s = match &spec.duration_s {
            Some(d) => {
                src.positive(d, "duration_s")?;
                Some(src.in_range(d, "duration_s", "a duration", strapsim_truth::config::DURATION_S, "s")?)
            }
            None => None,
        };
        if spec.segment.is_empty() && duration_s.is_none() {
            return Err(src.error_at(
                0,
                "segment",
                "a scenario needs at least one [[segment]] or a duration_s",
            ));
        }
        let fallback = origin.rsplit('/').next().unwrap_or(origin).trim_end_matches(".toml");
        Ok(Scenario {
            name: spec.name.unwrap_or_else(|| fallback.trim_start_matches("builtin:").to_owned()),
            description: spec.description.unwrap_or_default(),
            seed: spec.seed.unwrap_or(0),
            origin: origin.to_owned(),
            text: text.to_owned(),
            trajectory,
            duration_s,
            imu_preset: None,
            tables,
        })
    }

    /// Whether the scenario has the top-level table `name` (`--preset` gives it `[imu]`).
    pub fn has(&self, name: &str) -> bool {
        (name == "imu" && self.imu_preset.is_some()) || self.tables.iter().any(|t| t == name)
    }

    /// The `[imu]` table, with the `--preset` override applied.
    pub fn imu_spec(&self) -> Result<strapsim_imu::ImuSpec, ConfigError> {
        let mut spec: strapsim_imu::ImuSpec = self.section("imu")?.unwrap_or_default();
        if let Some(p) = self.imu_preset {
            spec.preset = Some(Value::new(0..0, p.to_owned()));
        }
        Ok(spec)
    }

    /// The scenario's source text, for errors that name file, line, column and key.
    pub fn source(&self) -> Source<'_> {
        Source::new(&self.origin, &self.text)
    }

    /// The top-level table `name` as `T`, if the scenario has it.
    pub fn section<T: DeserializeOwned>(&self, name: &str) -> Result<Option<T>, ConfigError> {
        self.source().section(name)
    }

    /// Applies the command line's rate, duration, seed and preset overrides.
    pub fn apply(&mut self, o: &Overrides) -> Result<()> {
        if let Some(seed) = o.seed {
            self.seed = seed;
        }
        if let Some(p) = o.preset {
            self.imu_preset = Some(p);
        }
        if let Some(r) = o.rate {
            if !(r.is_finite() && (1.0..=1e6).contains(&r)) {
                bail!("--rate: expected a rate in [1, 1e6] Hz, found {}", crate::args::num(r));
            }
            self.trajectory.imu_rate_hz = r;
        }
        if let Some(d) = o.duration {
            if !(d.is_finite() && d > 0.0 && d <= 1e7) {
                bail!("--duration: expected a duration in (0, 1e7] s, found {}", crate::args::num(d));
            }
            self.duration_s = Some(d);
        }
        Ok(())
    }

    /// The scenario's text with the command line's overrides written into it (`seed`,
    /// `imu_rate_hz`, `duration_s`, `[imu] preset`; the rest of the text, comments included, as
    /// it was), headed by a comment naming them: the run folder's `scenario.toml`, which the
    /// report reads and which runs the same chain again. Without overrides, the text itself.
    pub fn text_with(&self, o: &Overrides) -> Result<String> {
        if *o == Overrides::default() {
            return Ok(self.text.clone());
        }
        let mut flags = Vec::new();
        let mut doc: toml_edit::DocumentMut =
            self.text.parse().with_context(|| format!("{}: cannot edit the scenario", self.origin))?;
        if let Some(seed) = o.seed {
            match i64::try_from(seed) {
                Ok(seed) => {
                    flags.push(format!("--seed {seed}"));
                    doc["seed"] = toml_edit::value(seed);
                }
                // A TOML integer is an i64: such a seed is named, and the stages get it from
                // the command line as before.
                Err(_) => flags
                    .push(format!("--seed {seed} (above a TOML integer: give it again to run this file)")),
            }
        }
        if let Some(r) = o.rate {
            flags.push(format!("--rate {}", crate::args::num(r)));
            doc["imu_rate_hz"] = toml_edit::value(r);
        }
        if let Some(d) = o.duration {
            flags.push(format!("--duration {}", crate::args::num(d)));
            doc["duration_s"] = toml_edit::value(d);
        }
        if let Some(p) = o.preset {
            flags.push(format!("--preset {p}"));
            // `[imu]` or `imu = { … }`: its other keys stay.
            if !doc.get("imu").is_some_and(toml_edit::Item::is_table_like) {
                doc["imu"] = toml_edit::table();
            }
            doc["imu"]["preset"] = toml_edit::value(p);
        }
        Ok(format!("# strapsim run: {} of {}, with {}\n{doc}", self.name, self.origin, flags.join(" ")))
    }

    /// Builds every stage of the scenario's chain from its table once, as `run` does before it
    /// starts a process: a bad `[imu]` or `[denoise]` table is an error here.
    pub fn check_stages(&self) -> Result<()> {
        crate::chain::Chain::of(self).map(drop)
    }

    /// The truth generator of the scenario (with its duration).
    pub fn generator(&self) -> Result<TruthGenerator> {
        let g = TruthGenerator::new(&self.trajectory)?;
        Ok(match self.duration_s {
            Some(d) => g.with_duration(d),
            None => g,
        })
    }

    /// The scenario with a `[replay]` table appended (its text too: the run folder's
    /// `scenario.toml` says what ran), the rate and duration kept.
    pub fn with_replay(&self, spec: &crate::replay::ReplaySpec) -> Result<Scenario> {
        if self.has("replay") {
            bail!("--replay: scenario {} has a [replay] table already", self.name);
        }
        let table = toml::to_string(spec).context("cannot write the [replay] table")?;
        let text = format!("{}\n\n[replay]\n{table}", self.text.trim_end());
        let mut s = Scenario::parse(&self.origin, &text)?;
        s.trajectory.imu_rate_hz = self.trajectory.imu_rate_hz;
        s.duration_s = self.duration_s;
        Ok(s)
    }

    /// Loads `arg` and applies `overrides`.
    pub fn load_with(arg: &str, overrides: &Overrides) -> Result<Scenario> {
        let mut s = Scenario::load(arg)?;
        s.apply(overrides)?;
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overrides_are_written_into_the_scenario_text_keeping_the_rest() {
        let text = "# mine\nname = \"x\"\nimu_rate_hz = 100\nimu = { preset = \"adis16465\", temperature = { kind = \"constant\", value_c = 60.0 } }\n\
                    [initial]\nlat_deg = 1\nlon_deg = 2\nalt_m = 3\nspeed_m_s = 50\n\
                    [[segment]]\nkind = \"cruise\"\nduration_s = 10\n";
        let s = Scenario::parse("x.toml", text).unwrap();
        assert_eq!(s.text_with(&Overrides::default()).unwrap(), text);
        let o =
            Overrides { rate: Some(200.0), seed: Some(7), preset: Some("mpu6050"), ..Overrides::default() };
        let out = s.text_with(&o).unwrap();
        assert!(
            out.starts_with(
                "# strapsim run: x of x.toml, with --seed 7 --rate 200 --preset mpu6050\n# mine\n"
            ),
            "{out}"
        );
        let t: toml::Table = toml::from_str(&out).unwrap();
        assert_eq!(t["imu_rate_hz"].as_float(), Some(200.0));
        assert_eq!(t["seed"].as_integer(), Some(7));
        assert_eq!(t["imu"]["preset"].as_str(), Some("mpu6050"));
        assert_eq!(
            t["imu"]["temperature"]["value_c"].as_float(),
            Some(60.0),
            "the inline table's other keys stay"
        );
        let huge = Overrides { seed: Some(u64::MAX), ..Overrides::default() };
        assert!(s.text_with(&huge).unwrap().contains("--seed 18446744073709551615 (above a TOML integer"));
    }

    #[test]
    fn every_builtin_scenario_parses_and_can_be_flown() {
        for (name, text) in BUILTIN {
            let s = Scenario::parse(name, text).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(s.name, name);
            strapsim_truth::plan(&s.trajectory).unwrap_or_else(|e| panic!("{name}: {e}"));
            let end = s.generator().unwrap_or_else(|e| panic!("{name}: {e:#}")).planned_duration_s();
            assert!(end > 60.0, "{name} lasts {end} s");
            crate::chain::Chain::of(&s).unwrap_or_else(|e| panic!("{name}: {e:#}"));
        }
    }

    #[test]
    fn a_scenario_of_200_000_segments_parses_and_is_planned() {
        const N: usize = 200_000;
        let head = "imu_rate_hz = 100\n[initial]\nlat_deg = 1\nlon_deg = 2\nalt_m = 3\nspeed_m_s = 50\n";
        let mut text = String::from(head);
        for i in 0..N {
            text.push_str(if i % 2 == 0 {
                "[[segment]]\nkind = \"cruise\"\nduration_s = 1\n"
            } else {
                "[[segment]]\nkind = \"turn\"\nheading_change_deg = 90\nbank_deg = 30\n"
            });
        }
        let s = Scenario::parse("long.toml", &text).unwrap();
        assert_eq!(s.trajectory.segments.len(), N);
        // Segment i starts on line 7 + 3.5 i (cruises have 3 lines, turns 4).
        assert_eq!(s.trajectory.segment_origin(N - 1), format!("long.toml:{}", 7 + 7 * (N / 2 - 1) + 3));
        let plan = strapsim_truth::plan(&s.trajectory).unwrap();
        assert_eq!(plan.len(), N);
        assert_eq!(plan[N - 1].kind, "turn");
        // An error in the last segment names its line and column.
        let bad = format!("{text}[[segment]]\nkind = \"cruise\"\nduration_s = -1\n");
        let err = Scenario::parse("long.toml", &bad).unwrap_err();
        assert_eq!((err.line, err.column), (7 + 7 * N / 2 + 2, 14), "{err}");
        assert_eq!(err.key, format!("segment[{}].duration_s", N + 1));
    }

    #[test]
    fn unknown_scenario_keys_are_rejected_with_their_line() {
        let text = "imu_rate_hz = 100\n[initial]\nlat_deg = 1\nlon_deg = 2\nalt_m = 3\nspeed = 4\n";
        let err = Scenario::parse("s.toml", text).unwrap_err();
        assert_eq!((err.line, err.column), (6, 1));
        assert!(err.message.contains("unknown field `speed`"), "{err}");
    }

    #[test]
    fn a_table_no_stage_reads_is_rejected_naming_it() {
        let text = "imu_rate_hz = 100\nduration_s = 1\n[initial]\nlat_deg = 1\nlon_deg = 2\nalt_m = 3\n[imu_errors]\nx = 1\n";
        let err = Scenario::parse("s.toml", text).unwrap_err();
        assert_eq!((err.line, err.column, err.key.as_str()), (7, 1, "imu_errors"));
        assert!(err.message.starts_with("unknown key or table, expected one of name, "), "{err}");
    }
}
