//! The element type of tensors: `f32` for training and control, `f64` for
//! the finite-difference gradient checks that run the very same code.

use std::fmt::Debug;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// A real floating-point element that faer can multiply.
pub trait Scalar:
    faer::traits::RealField
    + Copy
    + Default
    + Debug
    + Send
    + Sync
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + PartialOrd
{
    const ZERO: Self;
    const ONE: Self;
    /// Short name written into checkpoints (`"f32"`, `"f64"`).
    const NAME: &'static str;
    fn from_f64(x: f64) -> Self;
    fn to_f64(self) -> f64;
    fn exp(self) -> Self;
    fn ln(self) -> Self;
    fn ln_1p(self) -> Self;
    fn tanh(self) -> Self;
    fn sqrt(self) -> Self;
    fn abs(self) -> Self;
    fn is_finite(self) -> bool;
    fn max(self, other: Self) -> Self;
    fn min(self, other: Self) -> Self;

    /// The element-wise Adam update (`crate::Adam`), with `flush` of tiny
    /// moments; f32 overrides it with a kernel compiled for the CPU's
    /// widest vectors.
    #[doc(hidden)]
    fn adam_update(p: &mut [Self], g: &[Self], m: &mut [Self], v: &mut [Self], c: [Self; 6], flush: bool) {
        crate::kernels::adam_update(p, g, m, v, c, flush);
    }

    /// `t = tanh(u)` and, with `log_det`, each row's `sum_j log(1 -
    /// tanh(u_j)^2)` (`Graph::squash`); exact here, f32 overrides it with
    /// the vectorised approximation of `fastmath.rs`.
    #[doc(hidden)]
    fn squash_rows(u: &[Self], t: &mut [Self], cols: usize, log_det: Option<&mut [Self]>) {
        let ln2 = Self::from_f64(std::f64::consts::LN_2);
        let two = Self::from_f64(2.0);
        let log_det_of = |x: Self| {
            let a = x.abs();
            two * ((ln2 - a) - (Self::ZERO - two * a).exp().ln_1p())
        };
        for (ti, &ui) in t.iter_mut().zip(u) {
            *ti = ui.tanh();
        }
        if let Some(ld) = log_det {
            for (l, row) in ld.iter_mut().zip(u.chunks(cols.max(1))) {
                *l = row.iter().fold(Self::ZERO, |s, &x| s + log_det_of(x));
            }
        }
    }
}

macro_rules! impl_scalar {
    ($t:ty, $name:literal, $adam:path) => {
        impl_scalar!($t, $name, $adam, {});
    };
    ($t:ty, $name:literal, $adam:path, { $($extra:item)* }) => {
        impl Scalar for $t {
            $($extra)*
            #[inline]
            fn adam_update(p: &mut [Self], g: &[Self], m: &mut [Self], v: &mut [Self], c: [Self; 6], flush: bool) {
                $adam(p, g, m, v, c, flush);
            }
            const ZERO: Self = 0.0;
            const ONE: Self = 1.0;
            const NAME: &'static str = $name;
            #[inline]
            fn from_f64(x: f64) -> Self {
                x as $t
            }
            #[inline]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline]
            fn exp(self) -> Self {
                <$t>::exp(self)
            }
            #[inline]
            fn ln(self) -> Self {
                <$t>::ln(self)
            }
            #[inline]
            fn ln_1p(self) -> Self {
                <$t>::ln_1p(self)
            }
            #[inline]
            fn tanh(self) -> Self {
                <$t>::tanh(self)
            }
            #[inline]
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            #[inline]
            fn abs(self) -> Self {
                <$t>::abs(self)
            }
            #[inline]
            fn is_finite(self) -> bool {
                <$t>::is_finite(self)
            }
            #[inline]
            fn max(self, other: Self) -> Self {
                <$t>::max(self, other)
            }
            #[inline]
            fn min(self, other: Self) -> Self {
                <$t>::min(self, other)
            }
        }
    };
}

impl_scalar!(f32, "f32", crate::kernels::adam_update_f32, {
    #[inline]
    fn squash_rows(u: &[f32], t: &mut [f32], cols: usize, log_det: Option<&mut [f32]>) {
        crate::fastmath::squash_rows(u, t, cols, log_det);
    }
});
impl_scalar!(f64, "f64", crate::kernels::adam_update);
