//! The IMU configuration as written in TOML (`[imu]` in a scenario, or a file of its own): every
//! key names its unit, every number keeps its span so that errors point at it. Validation into
//! SI is [`ImuConfig::from_spec`](crate::ImuConfig::from_spec).
//!
//! ```toml
//! preset = "adis16465"          # optional: start from a preset, the keys below override it
//!
//! [temperature]                 # optional; default: constant 25 °C
//! kind = "ramp"                 # constant | ramp | table | input
//! start_c = 20.0
//! end_c = 45.0
//! duration_s = 600.0            # ramp time; start_s (default 0) delays it
//!
//! [gyro]
//! arw_deg_sqrt_h = 0.15         # one number for all axes, or [x, y, z]
//! bias_instability_deg_h = 2.0
//! bias_instability_tau_s = 100.0
//! misalignment_mrad = [[0, 0.5, -0.3], [0.2, 0, 0.4], [-0.1, 0.6, 0]]
//! range_deg_s = 2000.0
//!
//! [[gyro.vibration]]
//! frequency_hz = 35.0
//! amplitude_deg_s = [0.2, 0.1, 0.0]
//!
//! [accel]
//! noise_density_ug_sqrt_hz = 23.0
//! lever_arm_m = [0.01, -0.02, 0.0]   # one point for all three, or one row per accelerometer
//! ```
//!
//! `[gyro]`, `[accel]` and their `[[vibration]]` terms have no field per key: each is a
//! [`Table`] read by the rows of [`quantities`], which accepts exactly the
//! keys of its rows (any other key is the parser's `unknown field` error, at the key) and reads
//! each value in the shape of its row's field (a wrong shape is a parse error at the value).
//!
//! Each quantity has several spellings, one per unit (see [`units`](crate::units) for the
//! table); giving two spellings of one quantity in the same table is an error. Number shapes:
//! per-axis quantities take a number (all axes) or `[x, y, z]`; matrices take `[[..], [..],
//! [..]]` (rows), and g-sensitivity also `[x, y, z]` (diagonal); temperature polynomials take
//! `[c1, c2, c3]` (all axes) or one such row per axis; the lever arm takes one point `[x, y, z]`
//! (all accelerometers) or one row per accelerometer.

use std::fmt;
use std::marker::PhantomData;

use serde::de::{DeserializeSeed, Error as _, MapAccess, Visitor};
use serde::{Deserialize, Deserializer};
use strapsim_config::Value;

use crate::quantities::{self, Field, Form, Matrix, PerAxis, Quantity, Triad};

fn number(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Float(x) => Some(*x),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

fn triple(v: &toml::Value) -> Option<[f64; 3]> {
    let a = v.as_array()?;
    if a.len() != 3 {
        return None;
    }
    Some([number(&a[0])?, number(&a[1])?, number(&a[2])?])
}

/// A per-axis quantity: one number for all three axes, or `[x, y, z]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axes(pub [f64; 3]);

impl<'de> Deserialize<'de> for Axes {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = toml::Value::deserialize(d)?;
        if let Some(x) = number(&v) {
            return Ok(Axes([x; 3]));
        }
        triple(&v).map(Axes).ok_or_else(|| D::Error::custom("expected a number (all axes) or [x, y, z]"))
    }
}

/// Three numbers `[a, b, c]` or three rows of three `[[..], [..], [..]]`; each key says what
/// the two forms mean (diagonal / full matrix, one polynomial for all axes / one per axis, ...).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rows3 {
    One([f64; 3]),
    Rows([[f64; 3]; 3]),
}

impl Rows3 {
    /// Every number, for finiteness checks.
    pub fn values(&self) -> Vec<f64> {
        match self {
            Rows3::One(a) => a.to_vec(),
            Rows3::Rows(m) => m.iter().flatten().copied().collect(),
        }
    }
}

impl<'de> Deserialize<'de> for Rows3 {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = toml::Value::deserialize(d)?;
        if let Some(a) = triple(&v) {
            return Ok(Rows3::One(a));
        }
        let rows = v.as_array().filter(|a| a.len() == 3).and_then(|a| {
            let r: Option<Vec<[f64; 3]>> = a.iter().map(triple).collect();
            r.map(|r| [r[0], r[1], r[2]])
        });
        rows.map(Rows3::Rows)
            .ok_or_else(|| D::Error::custom("expected [a, b, c] or three rows [[a, b, c], [..], [..]]"))
    }
}

/// How the temperature of the sensor evolves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TemperatureKind {
    /// `value_c` all the time.
    Constant,
    /// `start_c` until `start_s`, linearly to `end_c` over `duration_s`, then `end_c`.
    Ramp,
    /// Piecewise linear through `points = [[time_s, temp_c], ...]` (time strictly increasing),
    /// held constant before the first and after the last point.
    Table,
    /// The `temperature_c` of each input sample (e.g. a recorded log).
    Input,
}

impl TemperatureKind {
    pub fn as_str(self) -> &'static str {
        match self {
            TemperatureKind::Constant => "constant",
            TemperatureKind::Ramp => "ramp",
            TemperatureKind::Table => "table",
            TemperatureKind::Input => "input",
        }
    }
}

/// The `[temperature]` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TemperatureSpec {
    pub kind: Value<TemperatureKind>,
    pub value_c: Option<Value<f64>>,
    pub start_c: Option<Value<f64>>,
    pub end_c: Option<Value<f64>>,
    pub start_s: Option<Value<f64>>,
    pub duration_s: Option<Value<f64>>,
    pub points: Option<Value<Vec<Value<[f64; 2]>>>>,
}

/// A kind of quantity table, known by type while parsing, so that serde can read a list of such
/// tables ([`Field::Vibration`]) by the rows of its items.
pub trait Kind: 'static {
    /// Its rows.
    const QUANTITIES: &'static [Quantity];
    const TRIAD: Triad;
    /// How the parser names the table when a value of another type stands in its place.
    const EXPECTING: &'static str;
    /// The kind of the tables of its lists.
    type Item: Kind;
}

macro_rules! kinds {
    ($($(#[$doc:meta])* $kind:ident: $rows:ident, $triad:ident, $expecting:literal, $item:ident;)*) => {$(
        $(#[$doc])*
        #[derive(Debug, Clone, Copy)]
        pub struct $kind;
        impl Kind for $kind {
            const QUANTITIES: &'static [Quantity] = quantities::$rows;
            const TRIAD: Triad = Triad::$triad;
            const EXPECTING: &'static str = $expecting;
            type Item = $item;
        }
    )*};
}

kinds! {
    /// `[gyro]`.
    Gyro: TRIAD, Gyro, "struct GyroSpec", GyroVibration;
    /// `[accel]`.
    Accel: TRIAD, Accel, "struct AccelSpec", AccelVibration;
    /// `[[gyro.vibration]]`.
    GyroVibration: VIBRATION_TERM, Gyro, "struct GyroVibrationSpec", GyroVibration;
    /// `[[accel.vibration]]`.
    AccelVibration: VIBRATION_TERM, Accel, "struct AccelVibrationSpec", AccelVibration;
}

/// The value of one key, read in the shape of its row's field, with where it is written.
#[derive(Debug, Clone)]
pub enum Entry {
    PerAxis(PerAxis, Value<Axes>),
    Quantization(Value<Axes>),
    Matrix(Matrix, Form, Value<Rows3>),
    Frequency(Value<f64>),
    Vibration(Value<Vec<Value<Table>>>),
}

impl Entry {
    /// The byte offset where the value starts.
    pub fn start(&self) -> usize {
        match self {
            Entry::PerAxis(_, v) | Entry::Quantization(v) => v.span().start,
            Entry::Matrix(_, _, v) => v.span().start,
            Entry::Frequency(v) => v.span().start,
            Entry::Vibration(v) => v.span().start,
        }
    }
}

/// A table of quantities (`[gyro]`, `[[accel.vibration]]`, ...) as parsed: its rows, and the
/// keys given, in file order, each of them a key of one row (any other key is a parse error
/// that names it).
#[derive(Debug, Clone)]
pub struct Table {
    pub quantities: &'static [Quantity],
    pub triad: Triad,
    given: Vec<(&'static str, Entry)>,
}

impl Table {
    /// The value of `key`, if given.
    pub fn get(&self, key: &str) -> Option<&Entry> {
        self.given.iter().find(|(k, _)| *k == key).map(|(_, v)| v)
    }

    /// Every key of `quantities` for `triad`, in the order of the rows.
    pub fn keys(quantities: &'static [Quantity], triad: Triad) -> impl Iterator<Item = &'static str> {
        quantities.iter().flat_map(move |q| q.keys(triad).iter().map(|k| k.0))
    }
}

/// A [`Table`] read by the rows of `K`.
struct TableOf<K>(Table, PhantomData<K>);

impl<'de, K: Kind> Deserialize<'de> for TableOf<K> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_map(TableVisitor::<K>(PhantomData))
    }
}

/// For `#[serde(deserialize_with)]`: a table of kind `K`.
fn table<'de, D: Deserializer<'de>, K: Kind>(d: D) -> Result<Option<Table>, D::Error> {
    Ok(Some(TableOf::<K>::deserialize(d)?.0))
}

struct TableVisitor<K>(PhantomData<K>);

impl<'de, K: Kind> Visitor<'de> for TableVisitor<K> {
    type Value = TableOf<K>;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(K::EXPECTING)
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<TableOf<K>, A::Error> {
        let mut given = Vec::new();
        while let Some((key, field)) = map.next_key_seed(KeySeed::<K>(PhantomData))? {
            // The value is read in its field's shape, so that a wrong shape is a parse error at
            // the value.
            let v = match field {
                Field::PerAxis(f) => Entry::PerAxis(f, map.next_value()?),
                Field::Quantization => Entry::Quantization(map.next_value()?),
                Field::Matrix(m, form) => Entry::Matrix(m, form, map.next_value()?),
                Field::Frequency => Entry::Frequency(map.next_value()?),
                Field::Vibration => {
                    let list: Value<Vec<Value<TableOf<K::Item>>>> = map.next_value()?;
                    let span = list.span();
                    let items = list.into_inner().into_iter().map(|t| Value::new(t.span(), t.into_inner().0));
                    Entry::Vibration(Value::new(span, items.collect()))
                }
            };
            given.push((key, v));
        }
        for q in K::QUANTITIES.iter().filter(|q| q.required) {
            let keys = q.keys(K::TRIAD);
            if !keys.iter().any(|(k, _)| given.iter().any(|g| g.0 == *k)) {
                return Err(A::Error::missing_field(keys[0].0));
            }
        }
        Ok(TableOf(Table { quantities: K::QUANTITIES, triad: K::TRIAD, given }, PhantomData))
    }
}

/// Reads a key of a `K` table: the key and its row's field, or the parser's `unknown field`
/// error at the key.
struct KeySeed<K>(PhantomData<K>);

impl<'de, K: Kind> DeserializeSeed<'de> for KeySeed<K> {
    type Value = (&'static str, Field);

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        d.deserialize_identifier(self)
    }
}

impl<'de, K: Kind> Visitor<'de> for KeySeed<K> {
    type Value = (&'static str, Field);

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("field identifier")
    }

    fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Self::Value, E> {
        for q in K::QUANTITIES {
            if let Some((k, _)) = q.keys(K::TRIAD).iter().find(|(k, _)| *k == v) {
                return Ok((k, q.field));
            }
        }
        // Worded as serde words it for a struct with these fields.
        let keys: Vec<String> = Table::keys(K::QUANTITIES, K::TRIAD).map(|k| format!("`{k}`")).collect();
        Err(E::custom(format_args!("unknown field `{v}`, expected one of {}", keys.join(", "))))
    }
}

/// The `[imu]` table of a scenario, or a whole IMU file.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImuSpec {
    /// Start from this preset (see `strapsim presets`); every key given here overrides it, one
    /// quantity at a time (any spelling replaces the preset's value of that quantity).
    pub preset: Option<Value<String>>,
    pub temperature: Option<TemperatureSpec>,
    /// `[gyro]`, read by [`quantities::TRIAD`].
    #[serde(default, deserialize_with = "table::<_, Gyro>")]
    pub gyro: Option<Table>,
    /// `[accel]`, read by [`quantities::TRIAD`].
    #[serde(default, deserialize_with = "table::<_, Accel>")]
    pub accel: Option<Table>,
    /// A calibration file (`strapsim calibrate --out`) whose compensation the `imu` stage
    /// applies to its output (see [`crate::calibration`]); a relative path is taken from the
    /// working directory. Not part of the error model: [`crate::ImuConfig::from_spec`] ignores it.
    pub calibration: Option<Value<String>>,
}
