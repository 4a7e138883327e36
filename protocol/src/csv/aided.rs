//! The CSV layouts of the aided-navigation payloads (SPEC §9): `gnss.csv` ([`GNSS_HEADER`]),
//! `imu_errors.csv` ([`IMU_ERRORS_HEADER`]) and `ekf_state.csv` ([`EKF_STATE_HEADER`]). Angles of
//! positions in degrees as in truth and nav files, every other value in the unit its column
//! names; times in s; the integer codes (`fix_quality`, `satellites`, `content`, `updated`) as
//! integers.

use super::{CsvRecord, push_f64, push_f64s, push_head, push_time};
use crate::{EkfStateSample, GnssSample, ImuErrorsSample, SampleHeader, fix, s_to_ns};

pub const GNSS_HEADER: &str = concat!(
    "seq,time_s,valid_time_s,fix_quality,satellites,content,lat_deg,lon_deg,alt_m",
    ",vel_n_m_s,vel_e_m_s,vel_d_m_s,sigma_pos_n_m,sigma_pos_e_m,sigma_pos_d_m",
    ",sigma_vel_n_m_s,sigma_vel_e_m_s,sigma_vel_d_m_s"
);

const GNSS_COLUMNS: [&str; 18] = [
    "seq",
    "time_s",
    "valid_time_s",
    "fix_quality",
    "satellites",
    "content",
    "lat_deg",
    "lon_deg",
    "alt_m",
    "vel_n_m_s",
    "vel_e_m_s",
    "vel_d_m_s",
    "sigma_pos_n_m",
    "sigma_pos_e_m",
    "sigma_pos_d_m",
    "sigma_vel_n_m_s",
    "sigma_vel_e_m_s",
    "sigma_vel_d_m_s",
];

pub const IMU_ERRORS_HEADER: &str = concat!(
    "seq,time_s,gyro_bias_x_rad_s,gyro_bias_y_rad_s,gyro_bias_z_rad_s",
    ",gyro_bias_constant_x_rad_s,gyro_bias_constant_y_rad_s",
    ",gyro_bias_constant_z_rad_s,gyro_bias_temperature_x_rad_s",
    ",gyro_bias_temperature_y_rad_s,gyro_bias_temperature_z_rad_s",
    ",gyro_bias_gauss_markov_x_rad_s,gyro_bias_gauss_markov_y_rad_s",
    ",gyro_bias_gauss_markov_z_rad_s,gyro_bias_random_walk_x_rad_s",
    ",gyro_bias_random_walk_y_rad_s,gyro_bias_random_walk_z_rad_s",
    ",gyro_bias_ramp_x_rad_s,gyro_bias_ramp_y_rad_s,gyro_bias_ramp_z_rad_s",
    ",gyro_scale_factor_x,gyro_scale_factor_y,gyro_scale_factor_z,gyro_error_x_rad_s",
    ",gyro_error_y_rad_s,gyro_error_z_rad_s,accel_bias_x_m_s2,accel_bias_y_m_s2",
    ",accel_bias_z_m_s2,accel_bias_constant_x_m_s2,accel_bias_constant_y_m_s2",
    ",accel_bias_constant_z_m_s2,accel_bias_temperature_x_m_s2",
    ",accel_bias_temperature_y_m_s2,accel_bias_temperature_z_m_s2",
    ",accel_bias_gauss_markov_x_m_s2,accel_bias_gauss_markov_y_m_s2",
    ",accel_bias_gauss_markov_z_m_s2,accel_bias_random_walk_x_m_s2",
    ",accel_bias_random_walk_y_m_s2,accel_bias_random_walk_z_m_s2",
    ",accel_bias_ramp_x_m_s2,accel_bias_ramp_y_m_s2,accel_bias_ramp_z_m_s2",
    ",accel_scale_factor_x,accel_scale_factor_y,accel_scale_factor_z",
    ",accel_error_x_m_s2,accel_error_y_m_s2,accel_error_z_m_s2,temperature_c"
);

const IMU_ERRORS_COLUMNS: [&str; 51] = [
    "seq",
    "time_s",
    "gyro_bias_x_rad_s",
    "gyro_bias_y_rad_s",
    "gyro_bias_z_rad_s",
    "gyro_bias_constant_x_rad_s",
    "gyro_bias_constant_y_rad_s",
    "gyro_bias_constant_z_rad_s",
    "gyro_bias_temperature_x_rad_s",
    "gyro_bias_temperature_y_rad_s",
    "gyro_bias_temperature_z_rad_s",
    "gyro_bias_gauss_markov_x_rad_s",
    "gyro_bias_gauss_markov_y_rad_s",
    "gyro_bias_gauss_markov_z_rad_s",
    "gyro_bias_random_walk_x_rad_s",
    "gyro_bias_random_walk_y_rad_s",
    "gyro_bias_random_walk_z_rad_s",
    "gyro_bias_ramp_x_rad_s",
    "gyro_bias_ramp_y_rad_s",
    "gyro_bias_ramp_z_rad_s",
    "gyro_scale_factor_x",
    "gyro_scale_factor_y",
    "gyro_scale_factor_z",
    "gyro_error_x_rad_s",
    "gyro_error_y_rad_s",
    "gyro_error_z_rad_s",
    "accel_bias_x_m_s2",
    "accel_bias_y_m_s2",
    "accel_bias_z_m_s2",
    "accel_bias_constant_x_m_s2",
    "accel_bias_constant_y_m_s2",
    "accel_bias_constant_z_m_s2",
    "accel_bias_temperature_x_m_s2",
    "accel_bias_temperature_y_m_s2",
    "accel_bias_temperature_z_m_s2",
    "accel_bias_gauss_markov_x_m_s2",
    "accel_bias_gauss_markov_y_m_s2",
    "accel_bias_gauss_markov_z_m_s2",
    "accel_bias_random_walk_x_m_s2",
    "accel_bias_random_walk_y_m_s2",
    "accel_bias_random_walk_z_m_s2",
    "accel_bias_ramp_x_m_s2",
    "accel_bias_ramp_y_m_s2",
    "accel_bias_ramp_z_m_s2",
    "accel_scale_factor_x",
    "accel_scale_factor_y",
    "accel_scale_factor_z",
    "accel_error_x_m_s2",
    "accel_error_y_m_s2",
    "accel_error_z_m_s2",
    "temperature_c",
];

pub const EKF_STATE_HEADER: &str = concat!(
    "seq,time_s,valid_time_s,fix_quality,updated,gyro_bias_x_rad_s,gyro_bias_y_rad_s",
    ",gyro_bias_z_rad_s,accel_bias_x_m_s2,accel_bias_y_m_s2,accel_bias_z_m_s2",
    ",gnss_error_n_m,gnss_error_e_m,gnss_error_d_m,innovation_pos_n_m",
    ",innovation_pos_e_m,innovation_pos_d_m,innovation_vel_n_m_s,innovation_vel_e_m_s",
    ",innovation_vel_d_m_s,nis,sigma_pos_n_m,sigma_pos_e_m,sigma_pos_d_m",
    ",sigma_vel_n_m_s,sigma_vel_e_m_s,sigma_vel_d_m_s,sigma_att_n_rad,sigma_att_e_rad",
    ",sigma_att_d_rad,sigma_gyro_bias_x_rad_s,sigma_gyro_bias_y_rad_s",
    ",sigma_gyro_bias_z_rad_s,sigma_accel_bias_x_m_s2,sigma_accel_bias_y_m_s2",
    ",sigma_accel_bias_z_m_s2,sigma_gnss_error_n_m,sigma_gnss_error_e_m",
    ",sigma_gnss_error_d_m,corr_pos_ne,corr_pos_nd,corr_pos_ed,corr_vel_ne",
    ",corr_vel_nd,corr_vel_ed,corr_att_ne,corr_att_nd,corr_att_ed"
);

const EKF_STATE_COLUMNS: [&str; 48] = [
    "seq",
    "time_s",
    "valid_time_s",
    "fix_quality",
    "updated",
    "gyro_bias_x_rad_s",
    "gyro_bias_y_rad_s",
    "gyro_bias_z_rad_s",
    "accel_bias_x_m_s2",
    "accel_bias_y_m_s2",
    "accel_bias_z_m_s2",
    "gnss_error_n_m",
    "gnss_error_e_m",
    "gnss_error_d_m",
    "innovation_pos_n_m",
    "innovation_pos_e_m",
    "innovation_pos_d_m",
    "innovation_vel_n_m_s",
    "innovation_vel_e_m_s",
    "innovation_vel_d_m_s",
    "nis",
    "sigma_pos_n_m",
    "sigma_pos_e_m",
    "sigma_pos_d_m",
    "sigma_vel_n_m_s",
    "sigma_vel_e_m_s",
    "sigma_vel_d_m_s",
    "sigma_att_n_rad",
    "sigma_att_e_rad",
    "sigma_att_d_rad",
    "sigma_gyro_bias_x_rad_s",
    "sigma_gyro_bias_y_rad_s",
    "sigma_gyro_bias_z_rad_s",
    "sigma_accel_bias_x_m_s2",
    "sigma_accel_bias_y_m_s2",
    "sigma_accel_bias_z_m_s2",
    "sigma_gnss_error_n_m",
    "sigma_gnss_error_e_m",
    "sigma_gnss_error_d_m",
    "corr_pos_ne",
    "corr_pos_nd",
    "corr_pos_ed",
    "corr_vel_ne",
    "corr_vel_nd",
    "corr_vel_ed",
    "corr_att_ne",
    "corr_att_nd",
    "corr_att_ed",
];

fn push_u32(out: &mut Vec<u8>, v: u32) {
    out.push(b',');
    out.extend_from_slice(itoa::Buffer::new().format(v).as_bytes());
}

/// A count or code read back from its cell (the reader has checked it is a finite number).
fn to_u32(v: f64) -> u32 {
    v.clamp(0.0, u32::MAX as f64) as u32
}

fn take3(v: &[f64], at: usize) -> [f64; 3] {
    [v[at], v[at + 1], v[at + 2]]
}

impl CsvRecord for GnssSample {
    const HEADER: &'static str = GNSS_HEADER;
    const COLUMNS: &'static [&'static str] = &GNSS_COLUMNS;
    fn sim_time_ns(&self) -> i64 {
        self.header.sim_time_ns
    }
    fn write_row(&self, out: &mut Vec<u8>) {
        push_head(out, self.header.seq, self.header.sim_time_ns);
        push_time(out, self.valid_time_ns);
        push_u32(out, self.fix_quality);
        push_u32(out, self.satellites);
        push_u32(out, self.content);
        for v in [self.lat_rad.to_degrees(), self.lon_rad.to_degrees(), self.alt_m] {
            push_f64(out, v);
        }
        push_f64s(out, &self.vel_ned_m_s);
        push_f64s(out, &self.pos_sigma_ned_m);
        push_f64s(out, &self.vel_sigma_ned_m_s);
    }
    /// The counts and codes are whole numbers, `content` holds only the position and velocity
    /// bits, the sigmas are not negative and a fix is valid no later than it arrives.
    fn check_cells(sim_time_ns: i64, v: &[f64]) -> Result<(), (usize, String)> {
        // v[k] is column k + 2 (after seq and time_s).
        for (k, x) in v.iter().enumerate().take(4).skip(1) {
            if !(x.fract() == 0.0 && (0.0..=u32::MAX as f64).contains(x)) {
                return Err((k + 2, format!("expected a whole number in [0, 4294967295], found {x}")));
            }
        }
        if v[3] as u32 & !(fix::POSITION | fix::VELOCITY) != 0 {
            return Err((5, format!("expected 0-3 (1 position, 2 velocity, 3 both), found {}", v[3])));
        }
        for (k, x) in v.iter().enumerate().take(16).skip(10) {
            if *x < 0.0 {
                return Err((k + 2, format!("expected a standard deviation ≥ 0, found {x}")));
            }
        }
        let valid_ns = s_to_ns(v[0]);
        if valid_ns > sim_time_ns {
            return Err((
                2,
                format!(
                    "a fix is valid no later than it arrives: {} s is after time_s {} s",
                    v[0],
                    crate::ns_to_s(sim_time_ns)
                ),
            ));
        }
        Ok(())
    }
    fn from_cells(seq: u64, sim_time_ns: i64, v: &[f64]) -> Self {
        GnssSample {
            header: SampleHeader::new(seq, sim_time_ns),
            valid_time_ns: s_to_ns(v[0]),
            fix_quality: to_u32(v[1]),
            satellites: to_u32(v[2]),
            content: to_u32(v[3]),
            reserved: 0,
            lat_rad: v[4].to_radians(),
            lon_rad: v[5].to_radians(),
            alt_m: v[6],
            vel_ned_m_s: take3(v, 7),
            pos_sigma_ned_m: take3(v, 10),
            vel_sigma_ned_m_s: take3(v, 13),
        }
    }
}

impl ImuErrorsSample {
    /// The row's 49 values in file order: the triads, then the temperature.
    fn values(&self) -> [f64; 49] {
        let mut v = [0.0; 49];
        for (cells, t) in v.chunks_exact_mut(3).zip(self.triads()) {
            cells.copy_from_slice(t);
        }
        v[48] = self.temperature_c;
        v
    }

    /// The per-axis fields in file order.
    fn triads(&self) -> [&[f64; 3]; 16] {
        [
            &self.gyro_bias_rad_s,
            &self.gyro_bias_constant_rad_s,
            &self.gyro_bias_temperature_rad_s,
            &self.gyro_bias_gauss_markov_rad_s,
            &self.gyro_bias_random_walk_rad_s,
            &self.gyro_bias_ramp_rad_s,
            &self.gyro_scale_factor,
            &self.gyro_error_rad_s,
            &self.accel_bias_m_s2,
            &self.accel_bias_constant_m_s2,
            &self.accel_bias_temperature_m_s2,
            &self.accel_bias_gauss_markov_m_s2,
            &self.accel_bias_random_walk_m_s2,
            &self.accel_bias_ramp_m_s2,
            &self.accel_scale_factor,
            &self.accel_error_m_s2,
        ]
    }
}

impl CsvRecord for ImuErrorsSample {
    const HEADER: &'static str = IMU_ERRORS_HEADER;
    const COLUMNS: &'static [&'static str] = &IMU_ERRORS_COLUMNS;
    fn sim_time_ns(&self) -> i64 {
        self.header.sim_time_ns
    }
    fn write_row(&self, out: &mut Vec<u8>) {
        push_head(out, self.header.seq, self.header.sim_time_ns);
        push_f64s(out, &self.values());
    }
    fn all_finite(&self) -> Option<bool> {
        Some(self.values().iter().all(|v| v.is_finite()))
    }
    fn from_cells(seq: u64, sim_time_ns: i64, v: &[f64]) -> Self {
        let t = |i: usize| take3(v, 3 * i);
        ImuErrorsSample {
            header: SampleHeader::new(seq, sim_time_ns),
            gyro_bias_rad_s: t(0),
            gyro_bias_constant_rad_s: t(1),
            gyro_bias_temperature_rad_s: t(2),
            gyro_bias_gauss_markov_rad_s: t(3),
            gyro_bias_random_walk_rad_s: t(4),
            gyro_bias_ramp_rad_s: t(5),
            gyro_scale_factor: t(6),
            gyro_error_rad_s: t(7),
            accel_bias_m_s2: t(8),
            accel_bias_constant_m_s2: t(9),
            accel_bias_temperature_m_s2: t(10),
            accel_bias_gauss_markov_m_s2: t(11),
            accel_bias_random_walk_m_s2: t(12),
            accel_bias_ramp_m_s2: t(13),
            accel_scale_factor: t(14),
            accel_error_m_s2: t(15),
            temperature_c: v[48],
        }
    }
}

impl CsvRecord for EkfStateSample {
    const HEADER: &'static str = EKF_STATE_HEADER;
    const COLUMNS: &'static [&'static str] = &EKF_STATE_COLUMNS;
    fn sim_time_ns(&self) -> i64 {
        self.header.sim_time_ns
    }
    fn write_row(&self, out: &mut Vec<u8>) {
        push_head(out, self.header.seq, self.header.sim_time_ns);
        push_time(out, self.valid_time_ns);
        push_u32(out, self.fix_quality);
        push_u32(out, self.updated);
        for t in [
            &self.gyro_bias_rad_s,
            &self.accel_bias_m_s2,
            &self.gnss_error_ned_m,
            &self.pos_innovation_ned_m,
            &self.vel_innovation_ned_m_s,
        ] {
            push_f64s(out, t);
        }
        push_f64(out, self.nis);
        for t in [
            &self.pos_sigma_ned_m,
            &self.vel_sigma_ned_m_s,
            &self.att_sigma_rad,
            &self.gyro_bias_sigma_rad_s,
            &self.accel_bias_sigma_m_s2,
            &self.gnss_error_sigma_m,
            &self.pos_corr,
            &self.vel_corr,
            &self.att_corr,
        ] {
            push_f64s(out, t);
        }
    }
    fn from_cells(seq: u64, sim_time_ns: i64, v: &[f64]) -> Self {
        EkfStateSample {
            header: SampleHeader::new(seq, sim_time_ns),
            valid_time_ns: s_to_ns(v[0]),
            fix_quality: to_u32(v[1]),
            updated: to_u32(v[2]),
            gyro_bias_rad_s: take3(v, 3),
            accel_bias_m_s2: take3(v, 6),
            gnss_error_ned_m: take3(v, 9),
            pos_innovation_ned_m: take3(v, 12),
            vel_innovation_ned_m_s: take3(v, 15),
            nis: v[18],
            pos_sigma_ned_m: take3(v, 19),
            vel_sigma_ned_m_s: take3(v, 22),
            att_sigma_rad: take3(v, 25),
            gyro_bias_sigma_rad_s: take3(v, 28),
            accel_bias_sigma_m_s2: take3(v, 31),
            gnss_error_sigma_m: take3(v, 34),
            pos_corr: take3(v, 37),
            vel_corr: take3(v, 40),
            att_corr: take3(v, 43),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::csv::{CsvReader, CsvWriter};

    fn round_trip<T: CsvRecord + Copy>(s: &T) -> T {
        let mut w = CsvWriter::new::<T>(Vec::new(), "mem".into()).unwrap();
        w.write(s).unwrap();
        let text = String::from_utf8(w.finish().unwrap()).unwrap();
        assert!(text.starts_with(T::HEADER));
        let mut rows: Vec<T> = CsvReader::<_, T>::new(text.as_bytes(), "t.csv".into())
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap();
        assert_eq!(rows.len(), 1);
        rows.remove(0)
    }

    #[test]
    fn gnss_cells_that_are_no_count_code_sigma_or_validity_time_are_named() {
        let good = [2.0, 1.9, 1.0, 9.0, 3.0, 45.0, 7.0, 100.0, 1.0, 2.0, 3.0, 1.5, 1.5, 3.0, 0.1, 0.1, 0.2];
        let row = |v: &[f64]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(",");
        let read = |v: &[f64]| {
            let text = format!("{GNSS_HEADER}\n0,{}\n", row(v));
            CsvReader::<_, GnssSample>::new(text.as_bytes(), "g.csv".into()).unwrap().next().unwrap()
        };
        assert!(read(&good).is_ok());
        let cases = [
            (2, 7.5, "g.csv:2: fix_quality: expected a whole number in [0, 4294967295], found 7.5"),
            (3, -3.0, "g.csv:2: satellites: expected a whole number in [0, 4294967295], found -3"),
            (4, 99.0, "g.csv:2: content: expected 0-3 (1 position, 2 velocity, 3 both), found 99"),
            (12, -1.5, "g.csv:2: sigma_pos_e_m: expected a standard deviation ≥ 0, found -1.5"),
            (
                1,
                2.5,
                "g.csv:2: valid_time_s: a fix is valid no later than it arrives: 2.5 s is after time_s 2 s",
            ),
        ];
        for (k, bad, want) in cases {
            let mut v = good;
            v[k] = bad;
            assert_eq!(read(&v).unwrap_err().to_string(), want);
        }
    }

    /// The IMU error row tells its finiteness from its values, in the header's column order.
    #[test]
    fn every_value_column_of_the_imu_errors_row_is_checked_for_finite_values() {
        let cells: Vec<f64> = (0..49).map(|k| k as f64 + 0.5).collect();
        assert_eq!(ImuErrorsSample::from_cells(5, 60_000_000, &cells).values().to_vec(), cells);
        crate::csv::tests::every_value_column_is_checked_for_finite_values::<ImuErrorsSample>();
    }

    #[test]
    fn headers_match_their_column_lists() {
        assert_eq!(GNSS_HEADER, GNSS_COLUMNS.join(","));
        assert_eq!(IMU_ERRORS_HEADER, IMU_ERRORS_COLUMNS.join(","));
        assert_eq!(EKF_STATE_HEADER, EKF_STATE_COLUMNS.join(","));
    }

    #[test]
    fn aided_rows_round_trip() {
        let mut e = ImuErrorsSample { header: SampleHeader::new(4, 40_000_000), ..Default::default() };
        e.gyro_bias_rad_s = [1e-5, -2e-5, 3e-7];
        e.accel_error_m_s2 = [0.1 + 0.2, -1.0 / 3.0, 4.4e-115];
        e.temperature_c = 31.5;
        assert_eq!(round_trip(&e), e);
        let mut s = EkfStateSample { header: SampleHeader::new(2, 2_000_000_000), ..Default::default() };
        s.valid_time_ns = 1_900_000_000;
        s.fix_quality = 1;
        s.updated = 3;
        s.nis = 2.5;
        s.att_corr = [0.1, -0.2, 0.3];
        s.gnss_error_sigma_m = [1.0, 1.0, 2.0];
        assert_eq!(round_trip(&s), s);
        let g = GnssSample {
            header: SampleHeader::new(1, 1_100_000_000),
            valid_time_ns: 1_000_000_000,
            fix_quality: 1,
            satellites: 8,
            content: 3,
            reserved: 0,
            lat_rad: 0.25,
            lon_rad: -1.5,
            alt_m: 1000.5,
            vel_ned_m_s: [90.0, 0.5, -0.25],
            pos_sigma_ned_m: [1.5, 1.5, 3.0],
            vel_sigma_ned_m_s: [0.05; 3],
        };
        let back = round_trip(&g);
        assert!((back.lat_rad - g.lat_rad).abs() < 1e-16 && (back.lon_rad - g.lon_rad).abs() < 1e-15);
        assert_eq!(GnssSample { lat_rad: g.lat_rad, lon_rad: g.lon_rad, ..back }, g);
    }
}
