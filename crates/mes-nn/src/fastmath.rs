//! Branch-free f32 approximations of the tanh squash of SAC's policy
//! (`a = tanh(u)` and `log(1 - tanh(u)^2)`), for the bf16 update only.
//!
//! libm's `tanhf`, `expm1f`, `log1pf` and `expf` took 9% of a bf16 SAC
//! update: one call per element, never vectorised. Here both values come
//! from one `exp(-2|u|)` (range reduction and a polynomial) and a
//! `log1p` by its atanh series, in a loop that compiles to AVX-512. The
//! error (tested against f64) is a few f32 ulps, far below the bf16
//! rounding of the products these values feed; f32 runs keep libm and
//! their bits (`Graph::squash` is only taken on the bf16 path).

use multiversion::multiversion;

const LOG2E: f32 = std::f32::consts::LOG2_E;
/// `ln 2` split so that `n * LN2_HI` is exact for `|n| < 2^8`.
const LN2_HI: f32 = 0.693_145_75;
const LN2_LO: f32 = 1.428_606_8e-6;
/// Adding and subtracting `1.5 * 2^23` rounds an f32 below 2^22 to an integer.
const ROUND: f32 = 12_582_912.0;

/// `(tanh(u), log(1 - tanh(u)^2))`, the latter as `2 (ln 2 - |u| -
/// log1p(e))` with `e = exp(-2|u|)` (stable for any `u`).
#[inline(always)]
pub(crate) fn squash(u: f32) -> (f32, f32) {
    let a = u.abs();
    // exp(x) = 2^n exp(r), |r| <= ln(2) / 2; below -87 the result is 0 in
    // effect (2^-126), so x is clamped there and 2^n stays normal.
    let x = (-2.0 * a).max(-87.0);
    let n = (x * LOG2E + ROUND) - ROUND;
    let r = (x - n * LN2_HI) - n * LN2_LO;
    // expm1(r) to 2^-27 relative on |r| <= 0.347 (Taylor to r^7).
    let p = 1.0 / 5040.0;
    let p = p * r + 1.0 / 720.0;
    let p = p * r + 1.0 / 120.0;
    let p = p * r + 1.0 / 24.0;
    let p = p * r + 1.0 / 6.0;
    let p = p * r + 0.5;
    let q = r + r * r * p;
    let s = f32::from_bits(((n as i32 + 127) as u32) << 23);
    // expm1(x) = 2^n expm1(r) + (2^n - 1): no cancellation near x = 0,
    // where tanh(a) = -expm1(-2a) / (2 + expm1(-2a)) needs it.
    let em1 = s * q + (s - 1.0);
    let t = (-em1 / (2.0 + em1)).copysign(u);
    // log1p(e) = 2 atanh(z), z = e / (2 + e) in (0, 1/3]: the series to
    // z^13 is within 1e-8.
    let e = 1.0 + em1;
    let z = e / (2.0 + e);
    let z2 = z * z;
    let c = 1.0 / 13.0;
    let c = c * z2 + 1.0 / 11.0;
    let c = c * z2 + 1.0 / 9.0;
    let c = c * z2 + 1.0 / 7.0;
    let c = c * z2 + 1.0 / 5.0;
    let c = c * z2 + 1.0 / 3.0;
    let log1p_e = 2.0 * z * (1.0 + z2 * c);
    (t, 2.0 * ((std::f32::consts::LN_2 - a) - log1p_e))
}

/// `t = tanh(u)` element-wise and, with `log_det`, each row's
/// `sum_j log(1 - tanh(u_j)^2)` (rows of `cols` values). The values are
/// computed in flat runs of whole rows (at most [`RUN`] values, which
/// vectorise), the row sums after each run, left to right.
#[multiversion(targets("x86_64+avx512f+avx512vl+fma", "x86_64+avx2+fma"))]
pub(crate) fn squash_rows(u: &[f32], t: &mut [f32], cols: usize, log_det: Option<&mut [f32]>) {
    let n = t.len();
    let u = &u[..n];
    let Some(ld) = log_det else {
        for (ti, &ui) in t.iter_mut().zip(u) {
            *ti = squash(ui).0;
        }
        return;
    };
    let cols = cols.max(1);
    let rows_per_run = (RUN / cols).max(1);
    let mut d = [0.0f32; RUN];
    for ((tr, ur), lr) in
        t.chunks_mut(rows_per_run * cols).zip(u.chunks(rows_per_run * cols)).zip(ld.chunks_mut(rows_per_run))
    {
        if tr.len() > RUN {
            // One row wider than a run: element by element.
            for ((trow, urow), l) in tr.chunks_mut(cols).zip(ur.chunks(cols)).zip(lr.iter_mut()) {
                *l = trow.iter_mut().zip(urow).fold(0.0, |sum, (ti, &ui)| {
                    let (th, dl) = squash(ui);
                    *ti = th;
                    sum + dl
                });
            }
            continue;
        }
        let d = &mut d[..tr.len()];
        for ((ti, di), &ui) in tr.iter_mut().zip(d.iter_mut()).zip(ur) {
            (*ti, *di) = squash(ui);
        }
        for (l, drow) in lr.iter_mut().zip(d.chunks(cols)) {
            *l = drow.iter().fold(0.0, |sum, &x| sum + x);
        }
    }
}

/// Values per flat run of [`squash_rows`] (a 1 KiB stack buffer).
const RUN: usize = 256;

#[cfg(test)]
mod tests {
    use super::*;

    /// Against f64 over the range SAC sees and beyond (the clamp of `x` at
    /// -87, where `tanh` is 1 in f32 and the log is `2 (ln 2 - |u|)`).
    #[test]
    fn squash_is_within_a_few_ulps_of_f64() {
        let (mut worst_t, mut worst_l) = (0.0f64, 0.0f64);
        for i in -200_000..=200_000 {
            let u = i as f32 * 2.5e-4 * (1.0 + (i as f32 * 1e-3).sin().abs() * 200.0);
            let (t, l) = squash(u);
            let ud = f64::from(u);
            let (te, ae) = (ud.tanh(), ud.abs());
            let le = 2.0 * (std::f64::consts::LN_2 - ae - (-2.0 * ae).exp().ln_1p());
            // tanh: relative; log: absolute on the scale of |u| + 1 (the
            // formula subtracts |u| from ln 2).
            let et = if te == 0.0 { f64::from(t).abs() } else { ((f64::from(t) - te) / te).abs() };
            let el = (f64::from(l) - le).abs() / (1.0 + ae);
            assert!(et < 4e-7 && el < 4e-7, "u = {u}: tanh {t} vs {te}, log {l} vs {le}");
            (worst_t, worst_l) = (worst_t.max(et), worst_l.max(el));
        }
        // Really approximations of these functions, not something cruder.
        assert!(worst_t > 0.0 && worst_l > 0.0);
        assert_eq!(squash(0.0).0.to_bits(), 0);
        assert!(squash(0.0).1.abs() < 1e-7);
        assert_eq!(squash(-0.0).0.to_bits(), (-0.0f32).to_bits());
        assert_eq!(squash(100.0).0, 1.0);
        assert_eq!(squash(-100.0).0, -1.0);
    }

    #[test]
    fn squash_rows_sums_each_row() {
        // Rows that fill runs unevenly, one row per run, and rows wider than a run.
        for (rows, cols) in [(5, 7), (300, 12), (40, 256), (3, 300)] {
            let u: Vec<f32> = (0..rows * cols).map(|i| (i as f32 * 0.37).sin() * 3.0).collect();
            let mut t = vec![0.0; rows * cols];
            let mut ld = vec![0.0; rows];
            squash_rows(&u, &mut t, cols, Some(&mut ld));
            for r in 0..rows {
                let want = (0..cols).fold(0.0f32, |s, c| s + squash(u[r * cols + c]).1);
                assert_eq!(ld[r], want, "{rows}x{cols} row {r}");
                assert!((0..cols).all(|c| t[r * cols + c] == squash(u[r * cols + c]).0));
            }
            let mut t2 = vec![0.0; rows * cols];
            squash_rows(&u, &mut t2, cols, None);
            assert_eq!(t, t2);
        }
    }
}
