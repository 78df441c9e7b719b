//! The one place that asks whether the CPU has AVX2. A kernel with AVX2 intrinsics, or a plain
//! loop compiled once more with AVX2 enabled so that the compiler vectorises it with AVX2's
//! instructions (unsigned 16-bit minima, 256-bit lanes), runs where this says so; the plain
//! build, for any x86-64 or other CPU, runs elsewhere.
//!
//! `EGOCOMP_SIMD=portable` in the environment makes every dispatcher take the plain build even
//! on a CPU with AVX2, so that the kernels an aarch64 or an older x86-64 CPU runs can be tested
//! (and timed) on any machine. The variable is read once, at the first dispatch; any other value,
//! or none, means "detect".

/// The environment variable that forces the portable kernels.
pub(crate) const SWITCH: &str = "EGOCOMP_SIMD";

/// Whether a value of [`SWITCH`] forces the portable kernels: `portable`, in any case, with
/// surrounding blanks ignored.
fn forces_portable(value: Option<&str>) -> bool {
    value.is_some_and(|v| v.trim().eq_ignore_ascii_case("portable"))
}

/// Whether the AVX2 builds may run: the CPU has AVX2 and [`SWITCH`] does not force the portable
/// ones (both found out once, then a cached flag).
#[cfg(target_arch = "x86_64")]
pub(crate) fn detected() -> bool {
    static USE_AVX2: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *USE_AVX2.get_or_init(|| {
        let forced = forces_portable(std::env::var(SWITCH).ok().as_deref());
        !forced && std::arch::is_x86_feature_detected!("avx2")
    })
}

/// Which build of the kernels this process runs: `"avx2"` or `"portable"`.
#[cfg_attr(not(feature = "python"), allow(dead_code))]
pub(crate) fn kernels() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    if detected() {
        return "avx2";
    }
    "portable"
}

/// A plain loop built twice: once for any CPU and once more with AVX2 enabled, so that the
/// compiler vectorises it with AVX2's instructions, the latter run where [`detected`] says so.
///
/// `twice!([generics] (argument: Type, …) -> Return { body })` in a function whose arguments
/// (or locals) of those names and types are in scope evaluates `body` from a copy compiled for
/// AVX2, or from the portable build. The body is the same tokens in both builds, and should be a
/// call of an `#[inline(always)]` function, so that each build inlines its own copy of the loop.
macro_rules! twice {
    ([$($generics:tt)*] ($($arg:ident: $type:ty),* $(,)?) $(-> $ret:ty)? $body:block) => {{
        #[cfg(target_arch = "x86_64")]
        if $crate::avx2::detected() {
            #[target_feature(enable = "avx2")]
            unsafe fn avx2<$($generics)*>($($arg: $type),*) $(-> $ret)? $body
            // SAFETY: the CPU has AVX2.
            return unsafe { avx2($($arg),*) };
        }
        $body
    }};
}
pub(crate) use twice;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_portable_forces_the_portable_kernels() {
        for value in ["portable", "PORTABLE", " portable\n"] {
            assert!(forces_portable(Some(value)), "{value:?}");
        }
        for value in [None, Some(""), Some("auto"), Some("avx2"), Some("portabl")] {
            assert!(!forces_portable(value), "{value:?}");
        }
    }

    /// The dispatchers follow the switch this test process was started with, so that
    /// `EGOCOMP_SIMD=portable cargo test` runs every test on the portable kernels.
    #[test]
    fn the_dispatch_follows_the_switch() {
        let forced = forces_portable(std::env::var(SWITCH).ok().as_deref());
        #[cfg(target_arch = "x86_64")]
        let avx2 = !forced && std::arch::is_x86_feature_detected!("avx2");
        #[cfg(not(target_arch = "x86_64"))]
        let avx2 = false;
        assert_eq!(kernels(), if avx2 { "avx2" } else { "portable" });
    }
}
