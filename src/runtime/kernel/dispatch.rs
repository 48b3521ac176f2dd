//! Runtime choice of the instruction set, and the floating-point environment of the
//! compensator thread.

use super::soa::{run_batch, Fused, Lane, Separate};
use super::thermal::{run_batch_thermal, Thermal};
use super::{Prepared, TriadsIn, TriadsOut};

/// The builds of the batch loops.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Isa {
    /// AVX-512F with fused multiply-add: 16 f32 lanes (x86-64, detected at run time).
    Avx512,
    /// AVX2 with fused multiply-add (x86-64, detected at run time).
    Avx2Fma,
    /// The target's baseline (SSE2 on x86-64), multiply and add separate.
    Portable,
}

impl Isa {
    /// The best build this CPU runs.
    pub fn detect() -> Isa {
        if Isa::Avx512.is_available() {
            Isa::Avx512
        } else if Isa::Avx2Fma.is_available() {
            Isa::Avx2Fma
        } else {
            Isa::Portable
        }
    }

    /// Whether this CPU runs the build.
    pub fn is_available(self) -> bool {
        match self {
            Isa::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2Fma => is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma"),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => {
                Isa::Avx2Fma.is_available()
                    && is_x86_feature_detected!("avx512f")
                    && is_x86_feature_detected!("avx512vl")
            }
            #[cfg(not(target_arch = "x86_64"))]
            Isa::Avx2Fma | Isa::Avx512 => false,
        }
    }

    /// Name in reports.
    pub fn as_str(self) -> &'static str {
        match self {
            Isa::Avx512 => "avx512f+fma",
            Isa::Avx2Fma => "avx2+fma",
            Isa::Portable => "portable",
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline(never)]
fn run_avx2_fma<T: Lane>(p: &Prepared<T>, input: &TriadsIn<'_, T>, output: &mut TriadsOut<'_, T>) {
    run_batch::<T, Fused>(p, input, output)
}

// 512-bit vectors: LLVM's generic tuning does not cap the width at 256 bits, so the
// same loops use zmm registers here.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
#[inline(never)]
fn run_avx512<T: Lane>(p: &Prepared<T>, input: &TriadsIn<'_, T>, output: &mut TriadsOut<'_, T>) {
    run_batch::<T, Fused>(p, input, output)
}

#[inline(never)]
fn run_portable<T: Lane>(p: &Prepared<T>, input: &TriadsIn<'_, T>, output: &mut TriadsOut<'_, T>) {
    run_batch::<T, Separate>(p, input, output)
}

/// Run the batch loops of `isa`.
#[inline]
pub(super) fn run<T: Lane>(
    isa: Isa,
    p: &Prepared<T>,
    input: &TriadsIn<'_, T>,
    output: &mut TriadsOut<'_, T>,
) {
    match isa {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `Kernel` only holds `Avx2Fma` after `is_available` confirmed the CPU
        // has both features.
        Isa::Avx2Fma => unsafe { run_avx2_fma(p, input, output) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: as above, for AVX-512F, AVX-512VL, AVX2 and FMA.
        Isa::Avx512 => unsafe { run_avx512(p, input, output) },
        _ => run_portable(p, input, output),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn run_thermal_avx2_fma<T: Lane>(
    p: &Prepared<T>,
    th: &Thermal<T>,
    input: &TriadsIn<'_, T>,
    output: &mut TriadsOut<'_, T>,
) {
    run_batch_thermal::<T, Fused>(p, th, input, output, |p, i, o| run_avx2_fma(p, i, o))
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
fn run_thermal_avx512<T: Lane>(
    p: &Prepared<T>,
    th: &Thermal<T>,
    input: &TriadsIn<'_, T>,
    output: &mut TriadsOut<'_, T>,
) {
    run_batch_thermal::<T, Fused>(p, th, input, output, |p, i, o| run_avx512(p, i, o))
}

fn run_thermal_portable<T: Lane>(
    p: &Prepared<T>,
    th: &Thermal<T>,
    input: &TriadsIn<'_, T>,
    output: &mut TriadsOut<'_, T>,
) {
    run_batch_thermal::<T, Separate>(p, th, input, output, run_portable)
}

/// Run the thermal batch loops of `isa` (`p`: the coefficients at the reference
/// temperature, for triads without terms and samples without a temperature).
#[inline]
pub(super) fn run_thermal<T: Lane>(
    isa: Isa,
    p: &Prepared<T>,
    th: &Thermal<T>,
    input: &TriadsIn<'_, T>,
    output: &mut TriadsOut<'_, T>,
) {
    match isa {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: as in `run`: `Kernel` holds this ISA only if the CPU has it.
        Isa::Avx2Fma => unsafe { run_thermal_avx2_fma(p, th, input, output) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: as above.
        Isa::Avx512 => unsafe { run_thermal_avx512(p, th, input, output) },
        _ => run_thermal_portable(p, th, input, output),
    }
}

/// Flush subnormal results to zero and treat subnormal inputs as zero, for the calling
/// thread (x86-64 MXCSR FTZ and DAZ bits). Subnormal raw values are far below any
/// sensor's resolution, and without this a kernel runs 27–158× slower on them.
/// Returns whether the mode could be set on this target.
pub fn enable_flush_to_zero() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        const FTZ: u32 = 1 << 15;
        const DAZ: u32 = 1 << 6;
        let mut csr: u32 = 0;
        // SAFETY: stmxcsr/ldmxcsr read and write the SSE control register of this
        // thread only; setting FTZ and DAZ changes no memory and no other thread.
        unsafe {
            std::arch::asm!("stmxcsr [{}]", in(reg) &mut csr, options(nostack));
            csr |= FTZ | DAZ;
            std::arch::asm!("ldmxcsr [{}]", in(reg) &csr, options(nostack));
        }
        true
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}
