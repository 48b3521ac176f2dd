//! Seeded benchmark inputs: batches of raw triads in 64-byte-aligned columns. Shared
//! by `mimu bench` and the criterion bench `benches/kernels.rs` (which includes this
//! file as a module), so it uses only the library's public API.

use mimu::kernel::{AlignedVec, Lane, TriadsIn, TriadsOut};
use rand::{Rng, SeedableRng};

/// Six aligned columns: gyro x, y, z then accel x, y, z; and the temperature of each
/// sample, or none.
pub struct SoaBatch<T: Lane> {
    columns: [AlignedVec<T>; 6],
    temp_c: AlignedVec<T>,
}

impl<T: Lane> SoaBatch<T> {
    /// `n` zero samples.
    pub fn zeroed(n: usize) -> Self {
        Self {
            columns: std::array::from_fn(|_| AlignedVec::new(n)),
            temp_c: AlignedVec::new(0),
        }
    }

    /// The batch with a temperature for every sample: a linear ramp from `from_c` to
    /// `to_c` (°C) over the batch (both ends included), read with a resolution of
    /// `resolution_c` (°C; 0 for none), as a temperature sensor reads it.
    pub fn with_temp_ramp(mut self, from_c: f64, to_c: f64, resolution_c: f64) -> Self {
        let n = self.columns[0].len();
        let step = (to_c - from_c) / (n.max(2) - 1) as f64;
        self.temp_c = AlignedVec::new(n);
        for (i, t) in self.temp_c.iter_mut().enumerate() {
            let exact = from_c + step * i as f64;
            let read = if resolution_c > 0.0 {
                (exact / resolution_c).round() * resolution_c
            } else {
                exact
            };
            *t = T::from_f64(read);
        }
        self
    }

    /// Samples in the batch.
    #[allow(dead_code)] // used by `mimu bench` only, not by `benches/kernels.rs`
    pub fn len(&self) -> usize {
        self.columns[0].len()
    }

    /// The temperature of sample `i`, °C, if the batch has temperatures.
    #[allow(dead_code)] // as `len`
    pub fn temp_at(&self, i: usize) -> Option<f64> {
        self.temp_c.get(i).map(|t| t.to_f64())
    }

    /// The batch as kernel input.
    pub fn as_in(&self) -> TriadsIn<'_, T> {
        let c = &self.columns;
        TriadsIn {
            gyro: [&c[0], &c[1], &c[2]],
            accel: [&c[3], &c[4], &c[5]],
            temp_c: &self.temp_c,
        }
    }

    /// The batch as kernel output.
    pub fn as_out(&mut self) -> TriadsOut<'_, T> {
        let [c0, c1, c2, c3, c4, c5] = &mut self.columns;
        TriadsOut {
            gyro: [c0, c1, c2],
            accel: [c3, c4, c5],
        }
    }

    /// Copy every column of `other` into this batch (the memcpy baseline: the same
    /// bytes in and out as a kernel).
    pub fn copy_from(&mut self, other: &SoaBatch<T>) {
        for (dst, src) in self.columns.iter_mut().zip(&other.columns) {
            dst.copy_from_slice(src);
        }
    }

    /// Gyro triad `i` widened to f64.
    pub fn gyro_at(&self, i: usize) -> [f64; 3] {
        [0, 1, 2].map(|k| self.columns[k][i].to_f64())
    }

    /// Accel triad `i` widened to f64.
    pub fn accel_at(&self, i: usize) -> [f64; 3] {
        [3, 4, 5].map(|k| self.columns[k][i].to_f64())
    }

    /// Store sample `i`.
    #[allow(dead_code)] // the f64 reference of `benches/kernels.rs`, which shares this file
    pub fn set(&mut self, i: usize, gyro: [f64; 3], accel: [f64; 3]) {
        for k in 0..3 {
            self.columns[k][i] = T::from_f64(gyro[k]);
            self.columns[k + 3][i] = T::from_f64(accel[k]);
        }
    }
}

/// `n` raw samples drawn uniformly inside the unit's ranges (x/y gyros ±300, z ±3600,
/// accels ±50, nominal units), reproducible from `seed`.
pub fn raw_batch<T: Lane>(n: usize, seed: u64) -> SoaBatch<T> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let ranges = [300.0, 300.0, 3600.0, 50.0, 50.0, 50.0];
    let mut batch = SoaBatch::zeroed(n);
    for (column, range) in batch.columns.iter_mut().zip(ranges) {
        for v in column.iter_mut() {
            *v = T::from_f64(rng.random_range(-range..range));
        }
    }
    batch
}
