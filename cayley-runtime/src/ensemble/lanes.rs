//! [`Lanes`]: L doubles evaluated together, the value type of generated lane kernels.
//!
//! Every operation is elementwise and `#[inline(always)]`, written as a loop over the L
//! elements that LLVM turns into vector instructions (SSE2 by default; AVX2 and FMA, or
//! AVX-512F, inside the `#[target_feature]` function of [`crate::fma::run_lanes`] that runs a
//! kernel, AVX2 or AVX-512F inside the one of `fma::wide` that runs a lane integrator). Each
//! element goes through exactly the
//! operation the scalar code applies to it, so a lane kernel computes, lane by lane, the bits of
//! the scalar kernel under the same FMA policy.

use core::ops::{Add, Div, Mul, Neg, Sub};

use crate::fma::Fma;
use crate::system::RhsError;

/// L doubles, one per lane (structure-of-arrays element of a lane kernel).
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(transparent)]
pub struct Lanes<const L: usize>(pub [f64; L]);

impl<const L: usize> Default for Lanes<L> {
    fn default() -> Self {
        Self::ZERO
    }
}

impl<const L: usize> Lanes<L> {
    /// Every lane zero.
    pub const ZERO: Self = Lanes([0.0; L]);

    /// Every lane `v`.
    #[inline(always)]
    pub fn splat(v: f64) -> Self {
        Lanes([v; L])
    }

    /// 1 in lane `l` and 0 in the others: the seed of a forward-mode tangent whose lane `l`
    /// differentiates along its own direction (generated Jacobian kernels). Every lane is 0 when
    /// `l >= L`.
    ///
    /// The value is opaque to the optimizer ([`std::hint::black_box`]): a tangent body seeded
    /// with known zeros would otherwise be specialized lane by lane, the vector operations split
    /// into scalar ones (measured on the spacecraft's `rhs_jacobian` lane kernel, same bodies:
    /// 4 013 instructions per call with literal seeds, 3 587 with these).
    #[inline(always)]
    pub fn unit(l: usize) -> Self {
        std::hint::black_box(Lanes(super::array_with(|k| if k == l { 1.0 } else { 0.0 })))
    }

    /// `a[at..at + L]` as lanes (generated product kernels read four columns of Φ at once).
    ///
    /// # Panics
    ///
    /// When `at + L > N` (the generated code's offsets are constants within bounds).
    #[inline(always)]
    pub fn load<const N: usize>(a: &[f64; N], at: usize) -> Self {
        Lanes(super::array_with(|l| a[at + l]))
    }

    /// Writes the lanes to `a[at..at + L]`.
    ///
    /// # Panics
    ///
    /// When `at + L > N`.
    #[inline(always)]
    pub fn store<const N: usize>(self, a: &mut [f64; N], at: usize) {
        a[at..at + L].copy_from_slice(&self.0);
    }

    /// `f` applied to every lane.
    #[inline(always)]
    pub fn map(self, f: impl Fn(f64) -> f64) -> Self {
        let mut o = self;
        for x in o.0.iter_mut() {
            *x = f(*x);
        }
        o
    }

    /// `f` applied to every pair of lanes.
    #[inline(always)]
    pub fn zip(self, other: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        let mut o = self;
        for (x, y) in o.0.iter_mut().zip(other.0) {
            *x = f(*x, y);
        }
        o
    }

    /// |x| of every lane.
    #[inline(always)]
    pub fn abs(self) -> Self {
        self.map(f64::abs)
    }

    /// `f64::max` of every pair of lanes.
    #[inline(always)]
    pub fn max(self, other: Self) -> Self {
        self.zip(other, f64::max)
    }

    /// Whether every lane of every value of `v` is finite, lane by lane (x − x is 0 for a
    /// finite x and NaN otherwise).
    #[inline(always)]
    #[allow(clippy::eq_op)] // x − x is the point
    pub fn finite<const D: usize>(v: &[Self; D]) -> [bool; L] {
        // Four partial sums, not one chain of D dependent additions: every term is 0 or NaN, so
        // the order of the sum does not change the answer.
        let mut acc = [Self::ZERO; 4];
        for (i, x) in v.iter().enumerate() {
            acc[i % 4] = acc[i % 4] + (*x - *x);
        }
        ((acc[0] + acc[1]) + (acc[2] + acc[3])).0.map(|a| a == 0.0)
    }

    /// Lane `k` (0 when `k ≥ L`).
    #[inline]
    pub fn lane(&self, k: usize) -> f64 {
        self.0.get(k).copied().unwrap_or(0.0)
    }
}

macro_rules! binary {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<const L: usize> $tr for Lanes<L> {
            type Output = Self;
            #[inline(always)]
            #[allow(clippy::assign_op_pattern)]
            fn $f(self, rhs: Self) -> Self {
                let mut o = self;
                for (x, y) in o.0.iter_mut().zip(rhs.0) {
                    *x = *x $op y;
                }
                o
            }
        }
        impl<const L: usize> $tr<f64> for Lanes<L> {
            type Output = Self;
            #[inline(always)]
            #[allow(clippy::assign_op_pattern)]
            fn $f(self, rhs: f64) -> Self {
                let mut o = self;
                for x in o.0.iter_mut() {
                    *x = *x $op rhs;
                }
                o
            }
        }
        impl<const L: usize> $tr<Lanes<L>> for f64 {
            type Output = Lanes<L>;
            #[inline(always)]
            #[allow(clippy::assign_op_pattern)]
            fn $f(self, rhs: Lanes<L>) -> Lanes<L> {
                let mut o = rhs;
                for x in o.0.iter_mut() {
                    *x = self $op *x;
                }
                o
            }
        }
    };
}

binary!(Add, add, +);
binary!(Sub, sub, -);
binary!(Mul, mul, *);
binary!(Div, div, /);

impl<const L: usize> Neg for Lanes<L> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.map(|x| -x)
    }
}

macro_rules! unary {
    ($($f:ident),*) => {
        impl<const L: usize> Lanes<L> {
            $(
                #[doc = concat!("`f64::", stringify!($f), "` of every lane.")]
                #[inline(always)]
                pub fn $f(self) -> Self {
                    self.map(f64::$f)
                }
            )*
        }
    };
}

unary!(sqrt, sin, cos, tan, asin, acos, atan, sinh, cosh, tanh, exp, ln);

impl<const L: usize> Lanes<L> {
    /// `f64::atan2(y, x)` of every lane (`self` is y).
    #[inline(always)]
    pub fn atan2(self, x: Self) -> Self {
        self.zip(x, f64::atan2)
    }
}

/// `a·b + c` in every lane with the multiply-add of `F` (one rounding for
/// [`Fused`](crate::fma::Fused)).
#[inline(always)]
pub fn lane_fma<F: Fma, const L: usize>(a: Lanes<L>, b: Lanes<L>, c: Lanes<L>) -> Lanes<L> {
    let mut o = a;
    for ((x, y), z) in o.0.iter_mut().zip(b.0).zip(c.0) {
        *x = F::fma(*x, y, z);
    }
    o
}

/// The per-lane check of a lane kernel's LDLᵀ pivots (what the scalar `check_pivots` of a
/// generated model does, lane by lane): lane k's error is the first pivot of that lane that is
/// not a positive finite number (its `coordinate` is `None`; see [`check_pivots_named`]).
#[inline(always)]
pub fn check_pivots<const M: usize, const L: usize>(
    pivots: &[Lanes<L>; M],
) -> [Option<RhsError>; L] {
    check(pivots, |_| None)
}

/// [`check_pivots`] with the name of what each pivot belongs to (`names[i]` for pivot i, the
/// generated model's coordinate names in elimination order), as the scalar check reports it.
#[inline(always)]
pub fn check_pivots_named<const M: usize, const L: usize>(
    pivots: &[Lanes<L>; M],
    names: &[&'static str; M],
) -> [Option<RhsError>; L] {
    check(pivots, |i| Some(names[i]))
}

#[inline(always)]
fn check<const M: usize, const L: usize>(
    pivots: &[Lanes<L>; M],
    name: impl Fn(usize) -> Option<&'static str>,
) -> [Option<RhsError>; L] {
    if pivots_positive(pivots) {
        return [const { None }; L];
    }
    failed_pivots(pivots, name)
}

/// Whether every pivot of every lane is a positive finite number: the common case of
/// [`check_pivots`], in vector operations with no early exit, which a lane kernel calls at its
/// end (inside its FMA function) so that the lane-by-lane search runs only on a failure.
#[inline(always)]
pub fn pivots_positive<const M: usize, const L: usize>(pivots: &[Lanes<L>; M]) -> bool {
    // Finite: x − x is 0 (NaN for ±∞ and NaN); positive: the smallest pivot (`f64::min`
    // passes over a NaN, which the finiteness test catches).
    let smallest = pivots
        .iter()
        .fold(Lanes::splat(f64::INFINITY), |m, p| m.zip(*p, f64::min));
    Lanes::finite(pivots).iter().all(|&f| f) && smallest.0.iter().all(|&v| v > 0.0)
}

/// Each lane's first pivot that is not a positive finite number, once [`check`] found one.
#[cold]
#[inline(never)]
fn failed_pivots<const M: usize, const L: usize>(
    pivots: &[Lanes<L>; M],
    name: impl Fn(usize) -> Option<&'static str>,
) -> [Option<RhsError>; L] {
    // One result array, returned in place (building it in a closure and returning that made
    // the optimized build copy it, 160 bytes at L = 4, with `memcpy`).
    let mut out = [const { None }; L];
    let good = |v: f64| v > 0.0 && v < f64::INFINITY;
    for (k, o) in out.iter_mut().enumerate() {
        *o = pivots.iter().enumerate().find_map(|(i, p)| {
            let v = p.0[k];
            (!good(v)).then(|| RhsError::NotPositiveDefinite {
                pivot: i,
                value: v,
                coordinate: name(i),
            })
        });
    }
    out
}

/// A value with one scalar counterpart per lane: [`Lanes`] (an `f64` per lane) and arrays of
/// them (an array per lane), so that a generated lane parameter struct can take one sample's
/// parameters into one lane.
pub trait LaneValue {
    /// The value of one lane.
    type Scalar;
    /// Sets lane `k` to `v` (nothing when `k` is not a lane).
    fn set_lane(&mut self, k: usize, v: &Self::Scalar);
}

impl<const L: usize> LaneValue for Lanes<L> {
    type Scalar = f64;
    #[inline]
    fn set_lane(&mut self, k: usize, v: &f64) {
        if let Some(x) = self.0.get_mut(k) {
            *x = *v;
        }
    }
}

impl<T: LaneValue, const N: usize> LaneValue for [T; N] {
    type Scalar = [T::Scalar; N];
    #[inline]
    fn set_lane(&mut self, k: usize, v: &Self::Scalar) {
        for (x, s) in self.iter_mut().zip(v) {
            x.set_lane(k, s);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fma::{Fused, Unfused};

    /// `load` reads `a[at..at + L]` and `store` writes it back there and nowhere else.
    #[test]
    fn load_and_store_are_the_slice_at_an_offset() {
        let a: [f64; 7] = core::array::from_fn(|i| 1.5 * i as f64 - 2.0);
        let x = Lanes::<4>::load(&a, 2);
        assert_eq!(x.0, [a[2], a[3], a[4], a[5]]);
        let mut b = [0.0; 7];
        x.store(&mut b, 3);
        assert_eq!(b, [0.0, 0.0, 0.0, a[2], a[3], a[4], a[5]]);
        Lanes::<2>::load(&a, 5).store(&mut b, 0);
        assert_eq!(&b[..3], &[a[5], a[6], 0.0]);
    }

    #[test]
    fn operations_are_elementwise_and_exact() {
        let a = Lanes([1.0, -2.5, 3.0, 0.1]);
        let b = Lanes([0.3, 4.0, -1.0, 7.0]);
        for k in 0..4 {
            let (x, y) = (a.0[k], b.0[k]);
            assert_eq!((a + b).0[k], x + y);
            assert_eq!((a - b).0[k], x - y);
            assert_eq!((a * b).0[k], x * y);
            assert_eq!((a / b).0[k], x / y);
            assert_eq!((2.0 * a).0[k], 2.0 * x);
            assert_eq!((1.0 / a).0[k], 1.0 / x);
            assert_eq!((a - 0.5).0[k], x - 0.5);
            assert_eq!((-a).0[k], -x);
            assert_eq!(a.sin().0[k], x.sin());
            assert_eq!(b.atan2(a).0[k], y.atan2(x));
        }
        let e = 2f64.powi(-30);
        let (p, q, r) = (
            Lanes::<2>::splat(1.0 + e),
            Lanes::splat(1.0 - e),
            Lanes::splat(-1.0),
        );
        assert_eq!(lane_fma::<Fused, 2>(p, q, r).0, [-(e * e); 2]);
        assert_eq!(lane_fma::<Unfused, 2>(p, q, r).0, [0.0; 2]);
    }

    #[test]
    fn pivots_are_checked_per_lane() {
        let p = [Lanes([1.0, 2.0, 3.0]), Lanes([1.0, -1.0, f64::NAN])];
        assert_eq!(
            check_pivots_named(&p, &["a", "b"])[1],
            Some(RhsError::NotPositiveDefinite {
                pivot: 1,
                value: -1.0,
                coordinate: Some("b"),
            })
        );
        let e = check_pivots(&p);
        assert_eq!(e[0], None);
        assert_eq!(
            e[1],
            Some(RhsError::NotPositiveDefinite {
                pivot: 1,
                value: -1.0,
                coordinate: None,
            })
        );
        assert!(matches!(
            e[2],
            Some(RhsError::NotPositiveDefinite { pivot: 1, .. })
        ));
        let v = [
            Lanes([1.0, f64::INFINITY, 3.0]),
            Lanes([-1e308, 2.0, f64::NAN]),
        ];
        assert_eq!(Lanes::finite(&v), [true, false, false]);
        // The fast check: every pivot of every lane positive and finite, NaN included.
        assert!(pivots_positive(&[
            Lanes([1.0, 2.0]),
            Lanes([3.0, f64::MIN_POSITIVE])
        ]));
        for bad in [0.0, -0.0, -1.0, f64::INFINITY, f64::NAN, f64::NEG_INFINITY] {
            assert!(
                !pivots_positive(&[Lanes([1.0, 2.0]), Lanes([3.0, bad])]),
                "{bad}"
            );
            assert!(
                !pivots_positive(&[Lanes([bad, 2.0]), Lanes([3.0, 4.0])]),
                "{bad}"
            );
        }
        // Finite over more values than partial sums (every position of a non-finite one).
        for at in 0..7 {
            let mut w = [Lanes([1.0, -2.0]); 7];
            w[at] = Lanes([f64::NAN, 5.0]);
            assert_eq!(Lanes::finite(&w), [false, true], "{at}");
        }
        let mut m = [[Lanes::<3>::ZERO; 2]; 2];
        m.set_lane(1, &[[1.0, 2.0], [3.0, 4.0]]);
        m.set_lane(7, &[[9.0; 2]; 2]);
        assert_eq!(m[1][0].0, [0.0, 3.0, 0.0]);
    }
}
