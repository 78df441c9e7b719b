//! The one place that asks whether the CPU has AVX2. A kernel with AVX2 intrinsics, or a plain
//! loop compiled once more with AVX2 enabled so that the compiler vectorises it with AVX2's
//! instructions (unsigned 16-bit minima, 256-bit lanes), runs where this says so; the plain
//! build, for any x86-64 or other CPU, runs elsewhere.

/// Whether the CPU has AVX2 (detected once, then a cached flag).
#[cfg(target_arch = "x86_64")]
pub(crate) fn detected() -> bool {
    std::arch::is_x86_feature_detected!("avx2")
}
