//! The report as text, for a terminal.

use super::NoiseReport;
use std::fmt::Write;

impl NoiseReport {
    /// A table of the figures of each channel, SI and usual units, with 1σ intervals.
    pub fn summary_text(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{} samples at {:.3} Hz over {:.1} s ({} gaps); units: {}",
            self.samples, self.rate_hz, self.duration_s, self.gaps, self.units
        );
        let _ = writeln!(s, "confidence: {}", self.confidence);
        if let Some(st) = &self.stillness {
            let verdict = if st.still {
                "still".to_string()
            } else {
                format!("NOT still: {}", st.reasons.join("; "))
            };
            let _ = writeln!(
                s,
                "stillness ({} windows of 1 s, mean |f| {:.4} m/s^2): {verdict}",
                st.windows, st.accel_norm_m_s2
            );
        }
        let _ = writeln!(
            s,
            "\n{:<4} {:>34} {:>34} {:>34}",
            "axis",
            "white noise N [u/sqrt(Hz)]",
            "bias instability B [u]",
            "rate random walk K [u/s/sqrt(Hz)]"
        );
        for c in &self.channels {
            channel_rows(&mut s, c);
        }
        let _ = writeln!(
            s,
            "\nu = rad/s (gyro), m/s^2 (accel); '?' = region not clearly seen in the curve \
             (log too short, or the term is absent)."
        );
        let _ = writeln!(
            s,
            "Kalibr: gyroscope_noise_density {:.3e}, gyroscope_random_walk {:.3e}, \
             accelerometer_noise_density {:.3e}, accelerometer_random_walk {:.3e} \
             (largest axis)",
            self.gyro.noise_density,
            self.gyro.random_walk,
            self.accel.noise_density,
            self.accel.random_walk
        );
        s
    }
}

/// One channel's rows: its figures in SI with 1σ intervals ('?': not identified),
/// then in the usual units when it has them.
fn channel_rows(s: &mut String, c: &super::ChannelNoise) {
    let Some(f) = &c.figures else {
        let _ = writeln!(s, "{:<4} (no curve)", c.name);
        return;
    };
    let cell = |x: &super::figures::Figure| {
        format!(
            "{:.3e} [{:.2e},{:.2e}]{}",
            x.value,
            x.lo,
            x.hi,
            if x.identified { " " } else { "?" }
        )
    };
    let _ = writeln!(
        s,
        "{:<4} {:>34} {:>34} {:>34}",
        c.name,
        cell(&f.white),
        cell(&f.bias_instability),
        cell(&f.rate_random_walk)
    );
    if let Some(u) = &c.usual {
        let _ = writeln!(
            s,
            "{:<4} {:>34} {:>34} {:>34}",
            "",
            format!("{:.4} {}", u.random_walk, u.random_walk_unit),
            format!("{:.4} {}", u.bias_instability, u.bias_instability_unit),
            format!("{:.4} {}", u.rate_random_walk, u.rate_random_walk_unit)
        );
    }
}
