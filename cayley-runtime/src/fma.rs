//! Fused multiply-add for generated kernels, chosen once per call at run time.
//!
//! A generated hot kernel (`rhs`, `rhs_table2`, `lagrange_rhs`) comes in two bodies: one with
//! the multiply-adds the generator fused, generic over [`Fma`] (`F::fma(a, b, c)`), and the
//! program without them. [`run`] runs
//!
//! - the fused body with [`Fused`] (one rounding, `vfmadd` instructions) when the CPU has FMA:
//!   compiled with the `fma` target feature, or on x86-64 detected at run time
//!   (`is_x86_feature_detected!`, a cached flag: FMA and AVX2, as on every x86-64 CPU with FMA
//!   since 2013 except AMD's Piledriver family), inside a function compiled with
//!   `#[target_feature(enable = "avx2,fma")]` (AVX2 measured 2–3 % faster than FMA alone);
//! - the body without multiply-adds (the operations of the C emitter's output compiled with
//!   `-ffp-contract=off`, in the same order) otherwise, or when [`set_policy`] says
//!   [`FmaPolicy::Never`]. (The generated `Kernel::run` picks the body by [`Fma::FUSED`]; with
//!   [`Unfused`] it runs the unfused body.)
//!
//! Lane kernels (L states at once) run through [`run_lanes`], which adds a third body on x86-64:
//! the fused one compiled for AVX-512F where the CPU has it (512-bit registers for `Lanes<8>`;
//! the same bits as the AVX2 body).
//!
//! The two differ only in rounding: a fused multiply-add is at least as accurate as the separate
//! operations. Fusing halves the floating-point instructions of the `a·b + c` pairs, and scalar
//! double arithmetic runs on two execution ports, so the kernels are port-bound (see
//! BENCHMARKS.md). Results are therefore bit-identical across machines only with
//! [`FmaPolicy::Never`].
//!
//! The `unsafe` needed to call a `#[target_feature]` function lives here, so that generated code
//! is free of it (a crate with `#![forbid(unsafe_code)]` can include generated code).

use std::sync::atomic::{AtomicU8, Ordering};

/// How a generated kernel evaluates `a·b + c`.
pub trait Fma {
    /// Whether `fma` rounds once. A generated kernel runs its fused program (multiply-adds
    /// chosen for hardware FMA) when it does, and the program without multiply-adds otherwise.
    const FUSED: bool;
    /// `a·b + c`.
    fn fma(a: f64, b: f64, c: f64) -> f64;
}

/// `a·b + c` with one rounding ([`f64::mul_add`]).
#[derive(Copy, Clone, Debug)]
pub struct Fused;

impl Fma for Fused {
    const FUSED: bool = true;
    #[inline(always)]
    fn fma(a: f64, b: f64, c: f64) -> f64 {
        a.mul_add(b, c)
    }
}

/// `a * b + c` with two roundings.
#[derive(Copy, Clone, Debug)]
pub struct Unfused;

impl Fma for Unfused {
    const FUSED: bool = false;
    #[inline(always)]
    fn fma(a: f64, b: f64, c: f64) -> f64 {
        a * b + c
    }
}

/// A generated kernel together with its arguments, runnable with either [`Fma`].
///
/// Implementations must mark `run` `#[inline(always)]`, so that the kernel body is compiled into
/// the FMA-enabled caller.
pub trait Kernel {
    /// What the kernel returns.
    type Output;
    /// Evaluates the kernel with the multiply-adds of `F`.
    fn run<F: Fma>(self) -> Self::Output;
}

/// Whether generated kernels use fused multiply-adds.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Default)]
pub enum FmaPolicy {
    /// Fused when the CPU has FMA (the default).
    #[default]
    Auto,
    /// Never fused: `a * b + c` everywhere, results bit-identical on every machine.
    Never,
}

const AUTO: u8 = 0;
const NEVER: u8 = 1;

static POLICY: AtomicU8 = AtomicU8::new(AUTO);

/// Sets the policy of every generated kernel in the process (default [`FmaPolicy::Auto`]).
pub fn set_policy(policy: FmaPolicy) {
    let v = match policy {
        FmaPolicy::Auto => AUTO,
        FmaPolicy::Never => NEVER,
    };
    POLICY.store(v, Ordering::Relaxed);
}

/// The current policy.
pub fn policy() -> FmaPolicy {
    match POLICY.load(Ordering::Relaxed) {
        NEVER => FmaPolicy::Never,
        _ => FmaPolicy::Auto,
    }
}

/// Whether this CPU executes fused multiply-adds in hardware (what [`FmaPolicy::Auto`] uses; on
/// x86-64 without the compile-time `fma` feature: FMA and AVX2 detected at run time).
#[inline]
pub fn hardware_fma() -> bool {
    #[cfg(target_feature = "fma")]
    {
        true
    }
    #[cfg(all(
        not(target_feature = "fma"),
        any(target_arch = "x86", target_arch = "x86_64")
    ))]
    {
        std::is_x86_feature_detected!("fma") && std::is_x86_feature_detected!("avx2")
    }
    #[cfg(all(
        not(target_feature = "fma"),
        not(any(target_arch = "x86", target_arch = "x86_64"))
    ))]
    {
        // AArch64 has fused multiply-add in its base instruction set.
        cfg!(target_arch = "aarch64")
    }
}

/// Whether [`run`] uses [`Fused`] now (policy and hardware).
#[inline]
pub fn fused() -> bool {
    POLICY.load(Ordering::Relaxed) == AUTO && hardware_fma()
}

/// Runs a generated kernel with [`Fused`] when [`fused`] says so, otherwise with [`Unfused`].
#[inline]
pub fn run<K: Kernel>(kernel: K) -> K::Output {
    if fused() {
        run_fused(kernel)
    } else {
        kernel.run::<Unfused>()
    }
}

/// The kernel with [`Fused`], compiled for the FMA instructions; only called when
/// [`hardware_fma`] holds.
#[inline]
fn run_fused<K: Kernel>(kernel: K) -> K::Output {
    #[cfg(all(
        not(target_feature = "fma"),
        any(target_arch = "x86", target_arch = "x86_64")
    ))]
    {
        #[target_feature(enable = "avx2,fma")]
        fn with_fma<K: Kernel>(kernel: K) -> K::Output {
            kernel.run::<Fused>()
        }
        // SAFETY: `run` calls this only when `hardware_fma()` detected FMA and AVX2 on this CPU,
        // the one requirement of a function compiled with these target features.
        unsafe { with_fma(kernel) }
    }
    #[cfg(not(all(
        not(target_feature = "fma"),
        any(target_arch = "x86", target_arch = "x86_64")
    )))]
    {
        kernel.run::<Fused>()
    }
}

/// Runs a generated *lane* kernel (`cayley_codegen`'s `RustOptions::lanes`) like [`run`], with
/// one more body on x86-64: where the CPU has AVX-512F, the fused body compiled for it (with
/// AVX2 and FMA), so that a `Lanes<8>` value is one 512-bit register instead of two 256-bit
/// ones. Only the vector width changes — the same operations in the same order, each rounded
/// once — so every lane's result is the bits of the AVX2 body (and of the scalar kernel).
#[inline]
pub fn run_lanes<K: Kernel>(kernel: K) -> K::Output {
    if !fused() {
        return kernel.run::<Unfused>();
    }
    #[cfg(all(
        not(target_feature = "avx512f"),
        any(target_arch = "x86", target_arch = "x86_64")
    ))]
    {
        #[target_feature(enable = "avx512f,avx2,fma")]
        fn with_avx512<K: Kernel>(kernel: K) -> K::Output {
            kernel.run::<Fused>()
        }
        if avx512() {
            // SAFETY: AVX-512F detected here, FMA and AVX2 by `fused()`: the requirements of a
            // function compiled with these target features.
            return unsafe { with_avx512(kernel) };
        }
    }
    run_fused(kernel)
}

/// Whether this CPU has AVX-512F, so that [`run_lanes`] runs its AVX-512 body (with
/// hardware FMA); false off x86.
#[inline]
pub fn avx512() -> bool {
    #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
    {
        std::is_x86_feature_detected!("avx512f")
    }
    #[cfg(not(any(target_arch = "x86", target_arch = "x86_64")))]
    {
        false
    }
}

/// A computation [`wide`] runs; its `run` is `#[inline(always)]` and so is what it calls, so
/// that all of it is compiled into `wide`'s AVX2 (or AVX-512F) function.
pub(crate) trait Wide {
    /// What the computation returns.
    type Output;
    /// Runs the computation.
    fn run(self) -> Self::Output;
}

/// Runs `w` compiled for AVX2 where the CPU has it and the build does not already (x86-64), or
/// for AVX-512F where the CPU has that, for the lane integrators: their elementwise loops over
/// [`Lanes`](crate::ensemble::Lanes), inlined into this function, then use 256-bit (512-bit)
/// registers. Only the vector width changes: the operations and their order are the same and
/// Rust forms no multiply-adds (AVX-512F brings FMA instructions, which only `mul_add` would
/// use), so the results are the bits of the plain build.
#[inline]
pub(crate) fn wide<W: Wide>(w: W) -> W::Output {
    #[cfg(all(
        not(target_feature = "avx2"),
        any(target_arch = "x86", target_arch = "x86_64")
    ))]
    {
        #[target_feature(enable = "avx2")]
        fn with_avx2<W: Wide>(w: W) -> W::Output {
            w.run()
        }
        #[target_feature(enable = "avx512f,avx2")]
        fn with_avx512<W: Wide>(w: W) -> W::Output {
            w.run()
        }
        if avx512() {
            // SAFETY: AVX-512F (which includes AVX2) was detected on this CPU, the one
            // requirement of a function compiled with these target features.
            return unsafe { with_avx512(w) };
        }
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: AVX2 was detected on this CPU, the one requirement of a function compiled
            // with that target feature.
            return unsafe { with_avx2(w) };
        }
    }
    w.run()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// (1 + 2⁻³⁰)(1 − 2⁻³⁰) − 1 = −2⁻⁶⁰ exactly; with two roundings the product is 1 and the
    /// result 0.
    struct Probe;

    impl Kernel for Probe {
        type Output = f64;
        #[inline(always)]
        fn run<F: Fma>(self) -> f64 {
            let e = 2f64.powi(-30);
            F::fma(1.0 + e, 1.0 - e, -1.0)
        }
    }

    #[test]
    fn fused_rounds_once_and_unfused_twice() {
        let e = 2f64.powi(-30);
        assert_eq!(Fused::fma(1.0 + e, 1.0 - e, -1.0), -(e * e));
        assert_eq!(Unfused::fma(1.0 + e, 1.0 - e, -1.0), 0.0);
    }

    /// The only test that changes the process-wide policy (tests run in parallel threads).
    #[test]
    fn run_follows_the_policy_and_the_hardware() {
        let e = 2f64.powi(-30);
        assert_eq!(policy(), FmaPolicy::Auto);
        let auto = run(Probe);
        assert_eq!(auto, if hardware_fma() { -(e * e) } else { 0.0 });
        // The lane dispatch (its AVX-512 body where the CPU has AVX-512F) rounds the same way.
        assert_eq!(run_lanes(Probe), auto);
        set_policy(FmaPolicy::Never);
        assert_eq!(policy(), FmaPolicy::Never);
        assert!(!fused());
        assert_eq!(run(Probe), 0.0);
        assert_eq!(run_lanes(Probe), 0.0);
        set_policy(FmaPolicy::Auto);
        assert_eq!(run(Probe), auto);
    }
}
