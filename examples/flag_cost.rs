//! What the status bits cost next to the kernel, per sample, at batch 1024 (in cache):
//! the kernel alone, the kernel and the input's bits (`flag_batch`, plus
//! `flag_temperature` for thermal coefficients: the compensator's work before the
//! output check existed), and the kernel with [`Kernel::flag`] (input bits, range and
//! output check). Side by side in rotating order, median over trials.
//!
//! `cargo run --release --example flag_cost`

use mimu::kernel::status::{flag_batch, flag_temperature, RawLimits};
use mimu::kernel::{Kernel, Method, TriadsIn, TriadsOut};
use mimu::simulate::thermal_example;
use mimu::simulate::ImuTruth;
use std::hint::black_box;
use std::time::Instant;

const BATCH: usize = 1024;
const TRIALS: usize = 31;
const REPS: usize = 2000;

/// Raw columns of a unit turning in range, and a temperature ramp inside 20 … 40 °C.
fn columns() -> ([Vec<f32>; 6], Vec<f32>) {
    let raw = std::array::from_fn(|k| {
        (0..BATCH)
            .map(|i| [200.0, -150.0, 2000.0, 0.8, -0.6, 1.0][k] * (0.37 * i as f32).sin())
            .collect()
    });
    let temp = (0..BATCH)
        .map(|i| 20.0 + 20.0 * i as f32 / BATCH as f32)
        .collect();
    (raw, temp)
}

/// ns per sample of the three variants for one kernel: (run, run + input bits, run +
/// `Kernel::flag`).
fn measure(k: &Kernel<f32>, raw: &[Vec<f32>; 6], temp: &[f32]) -> [f64; 3] {
    let limits = RawLimits::default_unit();
    let input = TriadsIn {
        gyro: [&raw[0], &raw[1], &raw[2]],
        accel: [&raw[3], &raw[4], &raw[5]],
        temp_c: temp,
    };
    let mut out: [Vec<f32>; 6] = std::array::from_fn(|_| vec![0.0; BATCH]);
    let mut status = vec![0u8; BATCH];
    let valid = k.valid_temperature_range_c().unwrap_or([-1e30, 1e30]);
    let valid = valid.map(|t| t as f32);
    let mut ns = [Vec::new(), Vec::new(), Vec::new()];
    for trial in 0..TRIALS {
        for j in 0..3 {
            let v = (j + trial) % 3;
            let start = Instant::now();
            for _ in 0..REPS {
                let [o0, o1, o2, o3, o4, o5] = &mut out;
                let mut output = TriadsOut {
                    gyro: [o0, o1, o2],
                    accel: [o3, o4, o5],
                };
                let input = black_box(&input);
                k.run(input, &mut output);
                match v {
                    0 => {}
                    1 => {
                        flag_batch(&limits, input, &mut status);
                        if k.uses_temperature() {
                            flag_temperature(input, valid, &mut status);
                        }
                    }
                    _ => {
                        k.flag(&limits, input, &output, &mut status);
                    }
                }
                black_box(&mut status);
            }
            ns[v].push(start.elapsed().as_nanos() as f64 / (REPS * BATCH) as f64);
        }
    }
    ns.map(|mut t| {
        t.sort_by(f64::total_cmp);
        t[t.len() / 2]
    })
}

fn main() {
    let (raw, temp) = columns();
    let constant = ImuTruth::default_unit().exact_coefficients().unwrap();
    let thermal = thermal_example().unwrap();
    println!("ns/sample at batch {BATCH}, median of {TRIALS} trials");
    println!("coefficients  method              run    +input bits  +flag (with output)  output check / run");
    for (name, coeffs) in [("constant", &constant), ("thermal", &thermal)] {
        for method in Method::ALL_COMPENSATING {
            let k = Kernel::<f32>::new(method, coeffs).unwrap();
            let [run, before, after] = measure(&k, &raw, &temp);
            println!(
                "{name:<13} {:<18} {run:>6.3} {before:>12.3} {after:>20.3} {:>19.3}",
                method.as_str(),
                (after - before) / run
            );
        }
    }
}
