//! The streaming half of the segmenter: raw samples pushed one at a time (or in
//! chunks, in log order) are reduced to one summary per block of
//! [`SegmentOptions::block_samples`](super::SegmentOptions::block_samples) samples —
//! mean and within-block variance of the six outputs, the block's time range — so
//! that memory grows with the number of blocks, not of rows, and the per-sample work
//! is a few adds.

use crate::raw_log::RawSample;

/// Summary of one block of consecutive samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Block {
    /// Time of the block's first sample, ns.
    pub first_ns: u64,
    /// Time of its last sample, ns.
    pub last_ns: u64,
    /// Samples in the block.
    pub samples: u32,
    /// Mean raw output, gyro x, y, z then accelerometer x, y, z (sensor units).
    pub mean: [f64; 6],
    /// Within-block sample variance of each output, sensor units² (0 for one sample).
    pub var: [f32; 6],
}

/// Running sums of the block being filled, shifted by its first sample so that the
/// variance does not cancel catastrophically.
#[derive(Debug, Clone, Copy, Default)]
struct Open {
    first_ns: u64,
    last_ns: u64,
    n: u32,
    shift: [f64; 6],
    sum: [f64; 6],
    sq: [f64; 6],
}

/// Push-based reduction of a raw log to [`Block`]s.
#[derive(Debug, Clone)]
pub struct BlockReducer {
    block_samples: u32,
    open: Open,
    blocks: Vec<Block>,
    samples: u64,
    first_ns: Option<u64>,
    last_ns: u64,
    temp_c: bool,
}

impl BlockReducer {
    /// A reducer making blocks of `block_samples` samples (at least 2).
    pub fn new(block_samples: usize) -> Self {
        Self {
            block_samples: block_samples.clamp(2, u32::MAX as usize) as u32,
            open: Open::default(),
            blocks: Vec::new(),
            samples: 0,
            first_ns: None,
            last_ns: 0,
            temp_c: false,
        }
    }

    /// Add one sample (samples must come in log order: increasing `t_ns`).
    #[inline]
    pub fn push(&mut self, s: &RawSample) {
        let x = [
            s.gyro_raw[0],
            s.gyro_raw[1],
            s.gyro_raw[2],
            s.accel_raw[0],
            s.accel_raw[1],
            s.accel_raw[2],
        ];
        let o = &mut self.open;
        if o.n == 0 {
            o.first_ns = s.t_ns;
            o.shift = x;
            o.sum = [0.0; 6];
            o.sq = [0.0; 6];
            if self.first_ns.is_none() {
                self.first_ns = Some(s.t_ns);
                self.temp_c = s.temp_c.is_some();
            }
        }
        for (i, xi) in x.iter().enumerate() {
            let d = xi - o.shift[i];
            o.sum[i] += d;
            o.sq[i] += d * d;
        }
        o.n += 1;
        o.last_ns = s.t_ns;
        self.samples += 1;
        self.last_ns = s.t_ns;
        if o.n == self.block_samples {
            self.close();
        }
    }

    /// Add a chunk of samples in log order (what a parallel reader delivers).
    pub fn push_chunk(&mut self, chunk: &[RawSample]) {
        for s in chunk {
            self.push(s);
        }
    }

    fn close(&mut self) {
        let o = &mut self.open;
        let n = o.n as f64;
        let mut mean = [0.0; 6];
        let mut var = [0.0f32; 6];
        for i in 0..6 {
            let m = o.sum[i] / n;
            mean[i] = o.shift[i] + m;
            if o.n > 1 {
                var[i] = ((o.sq[i] - n * m * m) / (n - 1.0)).max(0.0) as f32;
            }
        }
        self.blocks.push(Block {
            first_ns: o.first_ns,
            last_ns: o.last_ns,
            samples: o.n,
            mean,
            var,
        });
        o.n = 0;
    }

    /// Samples pushed so far.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Close the last (partial) block and return the log's summary.
    pub fn finish(mut self) -> LogBlocks {
        if self.open.n > 0 {
            self.close();
        }
        LogBlocks {
            first_ns: self.first_ns.unwrap_or(0),
            last_ns: self.last_ns,
            samples: self.samples,
            temp_c: self.temp_c,
            blocks: self.blocks,
        }
    }
}

/// A whole log as blocks.
#[derive(Debug, Clone, PartialEq)]
pub struct LogBlocks {
    /// Time of the log's first sample, ns (the origin of the times in messages).
    pub first_ns: u64,
    /// Time of its last sample, ns.
    pub last_ns: u64,
    /// Samples in the log.
    pub samples: u64,
    /// Whether the first sample had a temperature (the log has `temp_c`).
    pub temp_c: bool,
    /// The blocks, in log order.
    pub blocks: Vec<Block>,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t_ns: u64, g: f64) -> RawSample {
        RawSample {
            line: 0,
            t_ns,
            gyro_raw: [g, 1e6 + g, 0.0],
            accel_raw: [0.0, 0.0, 1.0],
            temp_c: None,
        }
    }

    #[test]
    fn blocks_hold_mean_variance_and_time_range() {
        let mut r = BlockReducer::new(4);
        let chunk: Vec<_> = (0..10).map(|i| sample(i * 10, (i % 4) as f64)).collect();
        r.push_chunk(&chunk);
        let log = r.finish();
        assert_eq!(log.samples, 10);
        assert_eq!(log.blocks.len(), 3);
        let b = log.blocks[0];
        assert_eq!((b.first_ns, b.last_ns, b.samples), (0, 30, 4));
        assert_eq!(b.mean[0], 1.5);
        assert_eq!(b.mean[1], 1e6 + 1.5);
        // 0,1,2,3: sample variance 5/3, also on top of 1e6.
        assert!((b.var[0] - 5.0 / 3.0).abs() < 1e-6);
        assert!((b.var[1] - 5.0 / 3.0).abs() < 1e-6);
        assert_eq!(b.var[3], 0.0);
        assert_eq!(log.blocks[2].samples, 2);
        assert_eq!((log.first_ns, log.last_ns), (0, 90));
    }
}
