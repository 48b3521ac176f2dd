//! Where the compensator's served kernel time goes: the `direct` kernel (the batched
//! scenario's thermal unit, 1024 samples) run on a [`RawBatch`] into a
//! [`CorrectedBatch`] placed at controlled addresses, to tell arithmetic from
//! placement.
//!
//! Every wire array is 1024 × 4 bytes, one page, so the seven input columns of a batch
//! share one page offset and the six output columns another; only the distance
//! between the two, `(output − input) mod 4096`, and the pages' virtual addresses
//! change from one placement to the next. Three sweeps:
//!
//! 1. `offset`: input hot in L1, output at every 64-byte page offset from the input;
//! 2. `pages`: the same page offset, the output `k` pages further away (`k` = 1..64),
//!    which moves nothing but the virtual page numbers;
//! 3. `fresh`: the input written by a thread pinned to the other core just before the
//!    kernel reads it (as the publisher does), against the same input hot.
//!
//! Each figure is the median over `REPS` timed batches of ns per sample (`Instant`
//! around the kernel call, as the compensator's `IntervalTimer` is), after a warm-up.
//!
//! `cargo run --release --example placement [offset|pages|fresh|all]`

use mimu::kernel::{Kernel, Method, TriadsIn, TriadsOut};
use mimu::simulate::thermal_example;
use mimu::wire::{CorrectedBatch, RawBatch, BATCH_CAPACITY};
use std::alloc::{alloc_zeroed, Layout};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

/// Timed batches per figure.
const REPS: usize = 2000;
/// Untimed batches before each figure.
const WARM: usize = 200;
/// Samples per batch (the batched scenario's).
const N: usize = BATCH_CAPACITY;
/// Bytes of the arena the batches are placed in.
const ARENA: usize = 1 << 21;

fn main() {
    let what = std::env::args().nth(1).unwrap_or_else(|| "all".into());
    let coeffs = thermal_example().expect("example coefficients");
    let kernel = Kernel::<f32>::new(Method::Direct, &coeffs).expect("kernel");
    let arena = Arena::new();
    println!(
        "# isa {}; median ns/sample over {REPS} batches of {N}",
        kernel.isa()
    );
    if what == "offset" || what == "all" {
        sweep_offsets(&kernel, &arena);
    }
    if what == "pages" || what == "all" {
        sweep_pages(&kernel, &arena);
    }
    if what == "fresh" || what == "all" {
        fresh_vs_hot(&kernel, &arena);
    }
    if what == "pingpong" || what == "all" {
        println!(
            "pingpong {:.1} ns per round trip of a cache line, core 0 <-> 1",
            pingpong()
        );
    }
    if what == "stream" || what == "all" {
        for p in STREAMS {
            println!("stream {p:?} {:.3}", stream(&kernel, p));
        }
    }
    if what == "modes" {
        // The same patterns again and again, each beside a round-trip figure: whether
        // the slow figures come and go with the cost of moving a line between cores.
        for _ in 0..12 {
            let pp = pingpong();
            let read = stream(&kernel, pat(1040, 3, true, 0));
            let fresh = stream(&kernel, pat(1040, 3, true, 2));
            let hot_ns = hot(&kernel, arena.raw(0), arena.corrected(16 * 4096));
            println!("modes pingpong {pp:6.1} read-by-other {read:.3} taken-by-stores {fresh:.3} hot {hot_ns:.3}");
        }
    }
    if what == "methods" || what == "all" {
        compare_methods(&coeffs, &arena);
    }
}

/// One pattern of the `stream` sweep.
#[derive(Debug, Clone, Copy)]
struct Pattern {
    /// Raw chunks cycled through.
    raw: usize,
    /// Corrected chunks cycled through: with `monitor`, the chunk written was read by
    /// the other core `out - 1` batches earlier.
    out: usize,
    /// The other core reads each corrected batch after it was written (the monitor).
    monitor: bool,
    /// How the kernel's core takes the next corrected chunk for writing while it waits
    /// for the next raw batch: 0 not at all, 1 `prefetchw` of every line, 2 a store
    /// into every line.
    prewrite: u8,
}

const fn pat(raw: usize, out: usize, monitor: bool, prewrite: u8) -> Pattern {
    Pattern {
        raw,
        out,
        monitor,
        prewrite,
    }
}

/// The `stream` sweep: one chunk each; as many as a `mimu run` compensator cycles
/// through (1040 raw and 59 corrected chunks in one run's trace); and a corrected
/// chunk read by the monitor 2 batches before it is reused (the reuse distance of the
/// slow messages in the traces), without and with taking it for writing beforehand.
const STREAMS: [Pattern; 9] = [
    pat(1, 1, false, 0),
    pat(1040, 1, false, 0),
    pat(1040, 59, false, 0),
    pat(1040, 59, true, 0),
    pat(1040, 3, true, 0),
    pat(1040, 3, true, 1),
    pat(1040, 3, true, 2),
    pat(1040, 59, true, 2),
    pat(1, 1, true, 0),
];

/// `direct` against `inverse-per-sample`, hot and in the pipeline's pattern: whether a
/// difference in arithmetic survives the transfer of the batch.
fn compare_methods(coeffs: &mimu::coeffs::Coefficients, arena: &Arena) {
    let fast = pat(1040, 59, true, 2);
    let mut hot_ns = Vec::new();
    let mut stream_ns = Vec::new();
    for method in [Method::Direct, Method::InversePerSample] {
        let kernel = Kernel::<f32>::new(method, coeffs).expect("kernel");
        let rb = arena.raw(0);
        fill(rb, 3);
        hot_ns.push(hot(&kernel, arena.raw(0), arena.corrected(16 * 4096)));
        stream_ns.push(stream(&kernel, fast));
        println!(
            "methods {:20} hot {:.3} stream {:.3}",
            method.as_str(),
            hot_ns.last().unwrap(),
            stream_ns.last().unwrap()
        );
    }
    println!(
        "methods per-sample / direct: hot {:.2}, stream {:.2}",
        hot_ns[1] / hot_ns[0],
        stream_ns[1] / stream_ns[0]
    );
}

/// Median round trip of one cache line between a thread on core 0 and one on core 1,
/// ns: what moving a line another core just wrote costs here.
fn pingpong() -> f64 {
    let line = AtomicU64::new(0);
    let rounds = 20_000u64;
    let mut times = Vec::with_capacity(rounds as usize);
    std::thread::scope(|s| {
        s.spawn(|| {
            pin(1);
            for r in 0..rounds {
                while line.load(Ordering::Acquire) != 2 * r + 1 {
                    std::hint::spin_loop();
                }
                line.store(2 * r + 2, Ordering::Release);
            }
        });
        pin(0);
        for r in 0..rounds {
            let t = Instant::now();
            line.store(2 * r + 1, Ordering::Release);
            while line.load(Ordering::Acquire) != 2 * r + 2 {
                std::hint::spin_loop();
            }
            times.push(t.elapsed().as_nanos() as f64);
        }
    });
    median(times)
}

/// A zeroed, page-aligned ring of `count` chunks `stride` bytes apart (as an iceoryx2
/// pool lays them out), every page touched.
fn ring(count: usize, stride: usize) -> *mut u8 {
    let layout = Layout::from_size_align(count * stride + 4096, 4096).expect("layout");
    // SAFETY: a non-zero size; leaked on purpose.
    let p = unsafe { alloc_zeroed(layout) };
    assert!(!p.is_null(), "out of memory");
    for page in (0..layout.size()).step_by(4096) {
        // SAFETY: inside the allocation.
        unsafe { p.add(page).write_volatile(0) };
    }
    p
}

/// The pipeline's pattern: core 0 writes raw chunk `b % raw` (the publisher) and, with
/// `monitor`, first reads the corrected batch of the previous turn (the monitor); core
/// 1 waits for it and runs the kernel into corrected chunk `b % out` (the
/// compensator). Median ns/sample of the kernel.
fn stream(kernel: &Kernel<f32>, p: Pattern) -> f64 {
    let (rs, cs) = (size_of::<RawBatch>(), size_of::<CorrectedBatch>());
    let (rp, cp) = (ring(p.raw, rs) as usize, ring(p.out, cs) as usize);
    let turn = AtomicU64::new(0);
    let total = (WARM + REPS) as u64;
    let mut times = Vec::with_capacity(REPS);
    let chunk = |b: u64| (cp + (b as usize % p.out) * cs) as *mut CorrectedBatch;
    std::thread::scope(|s| {
        s.spawn(|| {
            pin(0);
            for b in 0..total {
                while turn.load(Ordering::Acquire) != 2 * b {
                    std::hint::spin_loop();
                }
                if p.monitor && b > 0 {
                    // SAFETY: the consumer finished that batch (turn is even).
                    std::hint::black_box(checksum(unsafe { &*chunk(b - 1) }));
                }
                let r = (rp + (b as usize % p.raw) * rs) as *mut RawBatch;
                // SAFETY: the consumer does not touch the batch until `turn` is odd.
                fill(unsafe { &mut *r }, b);
                turn.store(2 * b + 1, Ordering::Release);
            }
        });
        pin(1);
        for b in 0..total {
            if b > 0 && p.out > 2 {
                // The monitor read this chunk out - 2 turns ago and is done with it.
                match p.prewrite {
                    1 => prefetch_for_write(chunk(b)),
                    2 => store_into_lines(chunk(b)),
                    _ => {}
                }
            }
            while turn.load(Ordering::Acquire) != 2 * b + 1 {
                std::hint::spin_loop();
            }
            // SAFETY: the producer is done with both batches until `turn` is even.
            let (r, c) = unsafe {
                (
                    &*((rp + (b as usize % p.raw) * rs) as *const RawBatch),
                    &mut *chunk(b),
                )
            };
            let ns = timed(kernel, r, c);
            if b as usize >= WARM {
                times.push(ns);
            }
            turn.store(2 * b + 2, Ordering::Release);
        }
    });
    median(times) / N as f64
}

/// `prefetchw` every cache line of the six output columns of `c`.
fn prefetch_for_write(c: *mut CorrectedBatch) {
    // SAFETY: only addresses inside the batch are computed; a prefetch never faults.
    unsafe {
        let first = std::ptr::addr_of!((*c).gyro_rad_s) as *const u8;
        let last = std::ptr::addr_of!((*c).status) as *const u8;
        let mut p = first;
        while p < last {
            std::arch::asm!("prefetchw [{}]", in(reg) p, options(nostack, readonly, preserves_flags));
            p = p.add(64);
        }
    }
}

/// A store into every cache line of the six output columns of `c`.
fn store_into_lines(c: *mut CorrectedBatch) {
    // SAFETY: bytes inside the batch, which only this thread uses now.
    unsafe {
        let first = std::ptr::addr_of_mut!((*c).gyro_rad_s) as *mut u8;
        for line in (0..6 * 4 * N).step_by(64) {
            first.add(line).write_volatile(0);
        }
    }
}

/// What a monitor reads of a corrected batch: every output value.
fn checksum(c: &CorrectedBatch) -> f32 {
    c.gyro_rad_s
        .iter()
        .chain(&c.accel_m_s2)
        .flat_map(|col| col.iter())
        .sum()
}

/// A page-aligned, zeroed arena: batches are placed at chosen byte offsets in it.
struct Arena(*mut u8);

impl Arena {
    fn new() -> Self {
        let layout = Layout::from_size_align(ARENA, 4096).expect("layout");
        // SAFETY: a non-zero size; leaked on purpose (lives for the whole program).
        let p = unsafe { alloc_zeroed(layout) };
        assert!(!p.is_null(), "out of memory");
        Arena(p)
    }

    /// The raw batch at `offset` (a multiple of 64).
    #[allow(clippy::mut_from_ref)]
    fn raw(&self, offset: usize) -> &mut RawBatch {
        assert!(offset.is_multiple_of(64) && offset + size_of::<RawBatch>() <= ARENA);
        // SAFETY: inside the arena, 64-byte aligned, zeroed bytes are a valid batch;
        // callers never hold two overlapping batches.
        unsafe { &mut *(self.0.add(offset) as *mut RawBatch) }
    }

    /// The corrected batch at `offset` (a multiple of 64).
    #[allow(clippy::mut_from_ref)]
    fn corrected(&self, offset: usize) -> &mut CorrectedBatch {
        assert!(offset.is_multiple_of(64) && offset + size_of::<CorrectedBatch>() <= ARENA);
        // SAFETY: as in `raw`.
        unsafe { &mut *(self.0.add(offset) as *mut CorrectedBatch) }
    }
}

/// Fill a raw batch as the simulated unit would: in-range readings and temperatures.
fn fill(rb: &mut RawBatch, seed: u64) {
    for i in 0..N {
        let x = ((i as u64 + seed) % 97) as f32 * 0.01;
        for k in 0..3 {
            rb.gyro_raw[k][i] = 1.0 + x + k as f32;
            rb.accel_raw[k][i] = 0.1 * x - k as f32 * 0.3;
        }
        rb.temp_c[i] = 25.0 + x;
    }
}

/// Run the kernel once on `rb` into `cb`; ns for the call.
#[inline(never)]
fn timed(kernel: &Kernel<f32>, rb: &RawBatch, cb: &mut CorrectedBatch) -> f64 {
    let input = TriadsIn {
        gyro: [&rb.gyro_raw[0], &rb.gyro_raw[1], &rb.gyro_raw[2]],
        accel: [&rb.accel_raw[0], &rb.accel_raw[1], &rb.accel_raw[2]],
        temp_c: &rb.temp_c,
    };
    let [g0, g1, g2] = &mut cb.gyro_rad_s;
    let [a0, a1, a2] = &mut cb.accel_m_s2;
    let mut output = TriadsOut {
        gyro: [g0, g1, g2],
        accel: [a0, a1, a2],
    };
    let t = Instant::now();
    kernel.run(&input, &mut output);
    t.elapsed().as_nanos() as f64
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Median ns/sample with the input hot (same thread, same data every batch).
fn hot(kernel: &Kernel<f32>, rb: &RawBatch, cb: &mut CorrectedBatch) -> f64 {
    for _ in 0..WARM {
        timed(kernel, rb, cb);
    }
    median((0..REPS).map(|_| timed(kernel, rb, cb)).collect()) / N as f64
}

/// `(output array − input array) mod 4096` of a placement, bytes.
fn distance(rb: &RawBatch, cb: &CorrectedBatch) -> usize {
    (cb.gyro_rad_s[0].as_ptr() as usize).wrapping_sub(rb.gyro_raw[0].as_ptr() as usize) % 4096
}

/// Sweep 1: the output at every 64-byte page offset from the input.
fn sweep_offsets(kernel: &Kernel<f32>, arena: &Arena) {
    println!("## offset: (out - in) mod 4096 -> ns/sample (input hot)");
    let rb = arena.raw(0);
    fill(rb, 1);
    let base = 16 * 4096;
    for step in 0..64 {
        let cb = arena.corrected(base + step * 64);
        let d = distance(rb, cb);
        println!("offset {d:5} {:.3}", hot(kernel, arena.raw(0), cb));
    }
}

/// Sweep 2: the same page offset as the input, the output `k` pages further.
fn sweep_pages(kernel: &Kernel<f32>, arena: &Arena) {
    println!("## pages: output k pages after the input's end, (out - in) mod 4096 = 2048");
    let rb = arena.raw(0);
    fill(rb, 2);
    for k in 1..=64 {
        let cb = arena.corrected(10 * 4096 + k * 4096 + 2048 - 64);
        let d = distance(rb, cb);
        println!("pages {k:3} {d:5} {:.3}", hot(kernel, arena.raw(0), cb));
    }
}

/// Pin the calling thread to `core` (best effort: a figure is still printed).
fn pin(core: usize) {
    let ok = core_affinity::set_for_current(core_affinity::CoreId { id: core });
    if !ok {
        eprintln!("could not pin to core {core}");
    }
}

/// Sweep 3: the input written by another core just before each batch, at two
/// placements of the output (the slow and the fast distance of sweep 1).
fn fresh_vs_hot(kernel: &Kernel<f32>, arena: &Arena) {
    println!("## fresh: input written by core 1 before each batch vs hot; per distance");
    for d in [0usize, 64, 128, 256, 1024, 2048, 4032] {
        let cb_off = 16 * 4096 + (d + 4096 - 64) % 4096;
        let hot_ns = hot(kernel, arena.raw(0), arena.corrected(cb_off));
        let fresh_ns = fresh(kernel, arena, cb_off);
        println!(
            "fresh {:5} hot {hot_ns:.3} fresh {fresh_ns:.3} ratio {:.2}",
            distance(arena.raw(0), arena.corrected(cb_off)),
            fresh_ns / hot_ns
        );
    }
}

/// Median ns/sample with the input rewritten by a thread on core 1 before each batch
/// (the consumer on core 0 waits for it, then runs the kernel).
fn fresh(kernel: &Kernel<f32>, arena: &Arena, cb_off: usize) -> f64 {
    let turn = AtomicU64::new(0);
    let raw = arena.raw(0) as *mut RawBatch as usize;
    let total = WARM + REPS;
    let mut times = Vec::with_capacity(REPS);
    std::thread::scope(|s| {
        s.spawn(|| {
            pin(1);
            for b in 0..total as u64 {
                while turn.load(Ordering::Acquire) != 2 * b {
                    std::hint::spin_loop();
                }
                // SAFETY: the consumer does not touch the batch until `turn` is odd.
                fill(unsafe { &mut *(raw as *mut RawBatch) }, b);
                turn.store(2 * b + 1, Ordering::Release);
            }
        });
        pin(0);
        for b in 0..total as u64 {
            while turn.load(Ordering::Acquire) != 2 * b + 1 {
                std::hint::spin_loop();
            }
            let ns = timed(kernel, arena.raw(0), arena.corrected(cb_off));
            if b as usize >= WARM {
                times.push(ns);
            }
            turn.store(2 * b + 2, Ordering::Release);
        }
    });
    median(times) / N as f64
}
