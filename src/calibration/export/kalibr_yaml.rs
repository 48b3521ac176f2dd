//! Writing Kalibr's `imu.yaml` as Kalibr's parser (PyYAML, YAML 1.1) reads it: floats
//! with a dot and a signed exponent, the topic always a double-quoted string (YAML 1.1
//! reads a bare `on` as true, `null` as None, `123` as an integer, and Kalibr refuses a
//! `rostopic` that is not a string), the stream the file describes stated in its
//! comments, figures written without being identified marked, and mimu's intrinsics
//! under the mimu-named key `mimu_intrinsics` (see [`super::kalibr`]).

use super::kalibr::{KalibrImu, KalibrIntrinsics};
use nalgebra::Matrix3;
use std::fmt::Write;

/// Which of mimu's recorded streams the file is for: it decides the topic, the Kalibr
/// IMU model to run and whether mimu's intrinsics mean anything for it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KalibrStream {
    /// The compensated stream (`/mimu/<instance>/imu` of `mimu record`): Kalibr's
    /// `calibrated` model; mimu's intrinsics are already applied, none are written.
    Corrected,
    /// The raw stream scaled nominally to SI (`/mimu/<instance>/imu_raw` of `mimu record
    /// --raw`): Kalibr's `scale-misalignment` model; mimu's intrinsics of that stream
    /// go under `mimu_intrinsics` for comparison with Kalibr's estimate.
    Raw,
}

impl KalibrStream {
    /// The topic `mimu record` gives this stream of `instance`.
    pub fn topic(self, instance: &str) -> String {
        match self {
            Self::Corrected => format!("/mimu/{instance}/imu"),
            Self::Raw => format!("/mimu/{instance}/imu_raw"),
        }
    }

    /// The value of Kalibr's `--imu-models` for this stream.
    pub fn kalibr_model(self) -> &'static str {
        match self {
            Self::Corrected => "calibrated",
            Self::Raw => "scale-misalignment",
        }
    }
}

/// What an `imu.yaml` holds beside the noise block.
#[derive(Debug, Clone, Copy)]
pub struct KalibrExtras<'a> {
    /// The stream the file is for.
    pub stream: KalibrStream,
    /// mimu's intrinsics of the raw stream (written only for [`KalibrStream::Raw`]).
    pub intrinsics: Option<&'a KalibrIntrinsics>,
    /// The noise keys written although `mimu noise` did not identify them.
    pub unidentified: &'a [&'static str],
    /// Comment lines for the top of the file.
    pub comment: &'a str,
}

impl KalibrImu {
    /// The `imu.yaml` text.
    pub fn to_yaml(&self, extras: &KalibrExtras) -> String {
        let mut s = String::new();
        for l in extras.comment.lines() {
            let _ = writeln!(s, "# {l}");
        }
        let _ = writeln!(
            s,
            "# For {}, the topic below: run Kalibr with --imu-models {}.\n\
             # update_rate must be that bag's IMU rate (Kalibr discretizes the densities with it).",
            match extras.stream {
                KalibrStream::Corrected => "mimu's corrected stream",
                KalibrStream::Raw => "mimu's raw stream, scaled nominally to SI",
            },
            extras.stream.kalibr_model()
        );
        self.write_noise_keys(&mut s, extras.unidentified);
        let _ = writeln!(
            s,
            "rostopic: {}   #the IMU ROS topic",
            yaml_string(&self.rostopic)
        );
        let _ = writeln!(
            s,
            "update_rate: {}   #Hz (for discretization of the values above)",
            yaml_float(self.update_rate)
        );
        if !extras.unidentified.is_empty() {
            let keys: Vec<String> = extras.unidentified.iter().map(|k| yaml_string(k)).collect();
            let _ = writeln!(s, "mimu_unidentified: [{}]", keys.join(", "));
        }
        if let (KalibrStream::Raw, Some(i)) = (extras.stream, extras.intrinsics) {
            write_intrinsics(&mut s, i);
        }
        s
    }

    /// The four noise keys (Kalibr's order and comments), each marked when it is in
    /// `unidentified`.
    fn write_noise_keys(&self, s: &mut String, unidentified: &[&'static str]) {
        let mark = |key: &str| {
            if unidentified.contains(&key) {
                "  # NOT IDENTIFIED by mimu noise: a guess; record a longer static log"
            } else {
                ""
            }
        };
        for (head, key, value, unit) in [
            (
                "#Accelerometers",
                "accelerometer_noise_density",
                self.accelerometer_noise_density,
                "#Noise density (continuous-time), m/s^2/sqrt(Hz)",
            ),
            (
                "",
                "accelerometer_random_walk",
                self.accelerometer_random_walk,
                "#Bias random walk, m/s^3/sqrt(Hz)",
            ),
            (
                "#Gyroscopes",
                "gyroscope_noise_density",
                self.gyroscope_noise_density,
                "#Noise density (continuous-time), rad/s/sqrt(Hz)",
            ),
            (
                "",
                "gyroscope_random_walk",
                self.gyroscope_random_walk,
                "#Bias random walk, rad/s^2/sqrt(Hz)",
            ),
        ] {
            if !head.is_empty() {
                let _ = writeln!(s, "{head}");
            }
            let _ = writeln!(s, "{key}: {}   {unit}{}", yaml_float(value), mark(key));
        }
    }
}

/// mimu's intrinsics under `mimu_intrinsics` (a key Kalibr neither reads nor writes).
fn write_intrinsics(s: &mut String, i: &KalibrIntrinsics) {
    let _ = writeln!(
        s,
        "# mimu's own calibration of the raw stream, in the terms of Kalibr's\n\
         # scale-misalignment model, for comparison with Kalibr's estimate (Kalibr does not\n\
         # read it; its result file keeps it under this key). SI, biases and temperature\n\
         # terms not expressible; R_i_b turns mimu's body frame into the IMU frame i:\n\
         #   m_a = M_a (R_i_b a_b) + b_a\n\
         #   m_g = M_g (C_gyro_i R_i_b w_b) + A (C_gyro_i R_i_b a_b) + b_g"
    );
    let _ = writeln!(s, "mimu_intrinsics:");
    let _ = writeln!(s, "  model: {}", yaml_string("scale-misalignment"));
    let _ = writeln!(s, "  R_i_b: {}", yaml_matrix(&i.r_i_b));
    let _ = writeln!(s, "  accelerometers:");
    let _ = writeln!(s, "    M: {}", yaml_matrix(&i.accel_m));
    let _ = writeln!(s, "  gyroscopes:");
    let _ = writeln!(s, "    M: {}", yaml_matrix(&i.gyro_m));
    let _ = writeln!(s, "    A: {}   # rad/s per m/s^2", yaml_matrix(&i.gyro_a));
    let _ = writeln!(s, "    C_gyro_i: {}", yaml_matrix(&i.c_gyro_i));
}

/// A float PyYAML (YAML 1.1, Kalibr's parser) reads as a float: a dot in the mantissa
/// and a signed exponent (`1.86e-03`, never `1e-3`, which it reads as a string).
pub fn yaml_float(x: f64) -> String {
    let s = format!("{x:.9e}");
    match s.split_once('e') {
        Some((m, e)) => {
            let e: i32 = e.parse().unwrap_or(0);
            format!("{m}e{}{:02}", if e < 0 { '-' } else { '+' }, e.abs())
        }
        None => s,
    }
}

/// `s` as a YAML double-quoted scalar: a string in every YAML version whatever it
/// holds (`on`, `null`, `123`, `~`); `"` and `\` escaped, control and line-separator
/// characters as `\uXXXX`.
pub fn yaml_string(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if c.is_control() || matches!(c, '\u{2028}' | '\u{2029}' | '\u{feff}') => {
                let _ = write!(out, "\\u{:04x}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

fn yaml_matrix(m: &Matrix3<f64>) -> String {
    let rows: Vec<String> = (0..3)
        .map(|r| {
            let v: Vec<String> = (0..3).map(|c| yaml_float(m[(r, c)])).collect();
            format!("[{}]", v.join(", "))
        })
        .collect();
    format!("[{}]", rows.join(", "))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floats_are_written_as_pyyaml_reads_them() {
        assert_eq!(yaml_float(1.86e-3), "1.860000000e-03");
        assert_eq!(yaml_float(200.0), "2.000000000e+02");
        assert_eq!(yaml_float(0.0), "0.000000000e+00");
    }

    #[test]
    fn strings_are_double_quoted_and_escaped() {
        assert_eq!(yaml_string("on"), "\"on\"");
        assert_eq!(yaml_string("/mimu/imu"), "\"/mimu/imu\"");
        assert_eq!(yaml_string("a\"b\\c"), "\"a\\\"b\\\\c\"");
        assert_eq!(yaml_string("t\tn\n"), "\"t\\u0009n\\u000a\"");
    }
}
