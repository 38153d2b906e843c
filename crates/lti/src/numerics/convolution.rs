//! Convolution of sampled signals: all at once ([`convolve`]) and **online**
//! ([`OnlineConvolution`]), where the signal arrives one sample at a time and each sum is
//! needed before the next sample exists (a loop closed around a block: the block's present
//! output decides its next input).
//!
//! # The online sums
//!
//! With a kernel `w_0..w_n` known in advance and the samples `x_0, x_1, ...` pushed in order,
//! the history sum for the output index `k` (after `x_0..x_{k-1}` are pushed) is
//!
//! ```text
//! H_k = sum_{j=0}^{k-1} x_j w_{k-j}          (lags d = k - j >= 1).
//! ```
//!
//! Formed term by term this costs `k` products at step `k`, `n^2/2` over a run. Here the lags
//! are split (a semi-relaxed product, after van der Hoeven, "Relax, but don't be too lazy",
//! *J. Symbolic Comput.* 34(6), 2002; the kernel is known in advance, so only the signal is
//! "relaxed"):
//!
//! * lags `1 <= d < D` (`D` = [`OnlineConvolution::DIRECT_LAGS`]) are summed directly at
//!   every step (`D` products);
//! * lags `B <= d < 2B` for `B = D, 2D, 4D, ...`: when a block `x_{mB}..x_{(m+1)B-1}` is
//!   complete (at the push of its last sample), its products with `w_B..w_{2B-1}` are added
//!   to an accumulator at the output indices `(m+1)B .. (m+3)B - 2` (one linear convolution
//!   of two length-`B` sequences: directly for small `B`, by FFT for large `B`).
//!
//! Every pair `(j, k)` with lag `d >= D` is counted once, in the level whose range holds `d`,
//! and its block is complete in time: the block of `j = k - d <= k - B` ends at most at `k`.
//! A run of `n` steps costs `O(n D + n log^2 n)` instead of `O(n^2)`. The FFT sums differ
//! from the direct ones by rounding only (relative `~1e-15` of `sum |x_j w_{k-j}|`; tested
//! against the direct sums).

use num_complex::Complex64;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

/// The linear convolution `c_k = sum_j a_j b_{k-j}`, `k = 0..min(len a, len b)` (the first
/// `min(len a, len b)` values): directly for short signals and for a sparse `a` (a few
/// steps of an input), by FFT (rustfft) for long ones.
///
/// The FFT transforms both real signals at once as `a + i b` and separates their spectra
/// by the symmetry `A_m = (Z_m + conj Z_{M-m})/2`, `B_m = (Z_m - conj Z_{M-m})/(2i)`: two
/// transforms of `M >= 2n` points instead of three.
pub fn convolve(a: &[f64], b: &[f64]) -> Vec<f64> {
    let n = a.len().min(b.len());
    let nonzero = a[..n].iter().filter(|v| **v != 0.0).count();
    // Direct cost n * nonzero (zeros of `a` skipped) against about 30 n log2 n for the FFT.
    let fft_cost = 30.0 * n as f64 * (n.max(2) as f64).log2();
    // A piecewise-constant `a` (a held input of a few steps): a * b = (da) * (sum b), with
    // `da` the differences of `a` (a few nonzero) and `sum b` the running sums of `b`.
    let jumps = (0..n)
        .filter(|&j| a[j] != if j == 0 { 0.0 } else { a[j - 1] })
        .count();
    if n > 256 && jumps < nonzero && (jumps as f64) * (n as f64) <= fft_cost {
        let da: Vec<f64> = (0..n)
            .map(|j| a[j] - if j == 0 { 0.0 } else { a[j - 1] })
            .collect();
        let mut sums = Vec::with_capacity(n);
        let mut acc = 0.0;
        for v in &b[..n] {
            acc += v;
            sums.push(acc);
        }
        return direct(&da, &sums, n);
    }
    if n <= 256 || (nonzero as f64) * (n as f64) <= fft_cost {
        return direct(a, b, n);
    }
    let size = (2 * n).next_power_of_two();
    let (fwd, inv) = plans(size);
    // The separation of the spectra loses digits relative to the larger of the two signals:
    // `b` is scaled to the size of `a` first (by a power of two, exactly) and back after.
    let norm = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let (na, nb) = (norm(&a[..n]), norm(&b[..n]));
    if na == 0.0 || nb == 0.0 {
        return vec![0.0; n];
    }
    let scale = 2f64.powi((na / nb).log2().round() as i32);
    let mut z: Vec<Complex64> = a[..n]
        .iter()
        .zip(&b[..n])
        .map(|(&x, &y)| Complex64::new(x, y * scale))
        .collect();
    z.resize(size, Complex64::new(0.0, 0.0));
    fwd.process(&mut z);
    // The product A_m B_m = (Z_m^2 - conj(Z_{M-m})^2)/(4i), for every m at once.
    let mut p = vec![Complex64::new(0.0, 0.0); size];
    let quarter_i = Complex64::new(0.0, -0.25 / (size as f64 * scale));
    for m in 0..size {
        let zm = z[m];
        let zc = z[(size - m) % size].conj();
        p[m] = (zm * zm - zc * zc) * quarter_i;
    }
    inv.process(&mut p);
    p[..n].iter().map(|v| v.re).collect()
}

/// The first `n` values of `a * b` term by term, zeros of `a` skipped.
fn direct(a: &[f64], b: &[f64], n: usize) -> Vec<f64> {
    let mut out = vec![0.0; n];
    for (i, ai) in a[..n].iter().enumerate() {
        if *ai == 0.0 {
            continue;
        }
        for (o, bj) in out[i..].iter_mut().zip(b) {
            *o += ai * bj;
        }
    }
    out
}

thread_local! {
    /// One planner per thread: plans (twiddle tables) are built once per size and reused by
    /// every convolution of the thread.
    static PLANNER: std::cell::RefCell<FftPlanner<f64>> =
        std::cell::RefCell::new(FftPlanner::new());
}

/// The forward and inverse FFT plans of `size` points.
fn plans(size: usize) -> (Arc<dyn Fft<f64>>, Arc<dyn Fft<f64>>) {
    PLANNER.with(|p| {
        let mut p = p.borrow_mut();
        (p.plan_fft_forward(size), p.plan_fft_inverse(size))
    })
}

/// One level of the split: lags `B..2B`, the kernel segment `w_B..w_{2B-1}` and, for large
/// `B`, its spectrum on `2B` points.
#[derive(Debug)]
struct Level {
    block: usize,
    segment: Vec<f64>,
    spectrum: Option<Spectrum>,
}

struct Spectrum {
    values: Vec<Complex64>,
    forward: Arc<dyn Fft<f64>>,
    inverse: Arc<dyn Fft<f64>>,
}

impl std::fmt::Debug for Spectrum {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Spectrum")
            .field("len", &self.values.len())
            .finish()
    }
}

/// The kernel of an online convolution with its split precomputed (shareable between runs
/// and threads: [`OnlineConvolution::new`] takes it by `Arc`).
#[derive(Debug)]
pub struct OnlineKernel {
    w: Vec<f64>,
    levels: Vec<Level>,
}

impl OnlineKernel {
    /// The kernel `w_0..w_n`; sums are defined for output indices `k <= n`.
    pub fn new(w: &[f64]) -> OnlineKernel {
        let n = w.len().saturating_sub(1);
        let mut levels = Vec::new();
        let mut b = OnlineConvolution::DIRECT_LAGS;
        while b <= n {
            let hi = (2 * b).min(n + 1);
            let segment: Vec<f64> = (b..2 * b)
                .map(|d| if d < hi { w[d] } else { 0.0 })
                .collect();
            let spectrum = (b >= OnlineConvolution::FFT_BLOCK).then(|| {
                let (forward, inverse) = plans(2 * b);
                let mut values: Vec<Complex64> =
                    segment.iter().map(|&v| Complex64::new(v, 0.0)).collect();
                values.resize(2 * b, Complex64::new(0.0, 0.0));
                forward.process(&mut values);
                // The inverse transform's 1/(2B) folded into the kernel once.
                let scale = 1.0 / (2 * b) as f64;
                for v in values.iter_mut() {
                    *v *= scale;
                }
                Spectrum {
                    values,
                    forward,
                    inverse,
                }
            });
            levels.push(Level {
                block: b,
                segment,
                spectrum,
            });
            b *= 2;
        }
        OnlineKernel {
            w: w.to_vec(),
            levels,
        }
    }

    /// The kernel `w_0..w_n`.
    pub fn weights(&self) -> &[f64] {
        &self.w
    }
}

/// The history sums `H_k = sum_{j<k} x_j w_{k-j}` of a signal pushed one sample at a time
/// (module docs).
///
/// ```
/// use canalid_lti::numerics::convolution::{OnlineConvolution, OnlineKernel};
/// use std::sync::Arc;
/// let w: Vec<f64> = (0..=300).map(|m| (-0.01 * m as f64).exp()).collect();
/// let mut c = OnlineConvolution::new(Arc::new(OnlineKernel::new(&w)));
/// let mut x = Vec::new();
/// for k in 0..300 {
///     // The loop y_k = 1 - 0.01 H_k, x_k = y_k: each sample depends on the sums before it.
///     let y = 1.0 - 0.01 * c.history();
///     c.push(y);
///     x.push(y);
///     let direct: f64 = (0..=k).map(|j| x[j] * w[k + 1 - j]).sum();
///     assert!((c.history() - direct).abs() < 1e-12 * direct.abs().max(1.0));
/// }
/// ```
#[derive(Debug)]
pub struct OnlineConvolution {
    kernel: Arc<OnlineKernel>,
    x: Vec<f64>,
    acc: Vec<f64>,
    buffer: Vec<Complex64>,
    scratch: Vec<Complex64>,
}

impl OnlineConvolution {
    /// Lags summed directly at every step (below them the split's blocks would cost more
    /// than they save).
    pub const DIRECT_LAGS: usize = 32;
    /// Blocks at least this long are convolved by FFT, shorter ones directly (about where
    /// `B^2` products cost more than two transforms of `2B` points).
    pub const FFT_BLOCK: usize = 256;

    /// A convolution with no sample pushed yet.
    pub fn new(kernel: Arc<OnlineKernel>) -> OnlineConvolution {
        let n = kernel.w.len();
        OnlineConvolution {
            kernel,
            x: Vec::with_capacity(n),
            acc: vec![0.0; n],
            buffer: Vec::new(),
            scratch: Vec::new(),
        }
    }

    /// The samples pushed so far.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// No sample pushed yet.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// The kernel `w_0..w_n`.
    pub fn weights(&self) -> &[f64] {
        &self.kernel.w
    }

    /// The samples pushed so far.
    pub fn samples(&self) -> &[f64] {
        &self.x
    }

    /// `H_k` for `k` = [`OnlineConvolution::len`]: `sum_{j<k} x_j w_{k-j}` (0 past the
    /// kernel's end).
    pub fn history(&self) -> f64 {
        let k = self.x.len();
        let w = &self.kernel.w;
        if k >= w.len() {
            return 0.0;
        }
        let top = k.min(Self::DIRECT_LAGS - 1);
        let mut s = self.acc[k];
        for d in 1..=top {
            s += self.x[k - d] * w[d];
        }
        s
    }

    /// Appends the next sample `x_k` and adds the blocks it completes to the future sums.
    pub fn push(&mut self, value: f64) {
        // The fields apart: the kernel is read while the sums and buffers are written.
        let OnlineConvolution {
            kernel,
            x,
            acc,
            buffer,
            scratch,
        } = self;
        x.push(value);
        let len = x.len();
        let limit = acc.len();
        for level in &kernel.levels {
            let b = level.block;
            if len % b != 0 {
                // Blocks of larger levels are multiples of this one: none completes either.
                break;
            }
            if len >= limit {
                break;
            }
            let block = &x[len - b..len];
            // c_{a+i} += x_{len-B+a} w_{B+i} lands on the output index len + a + i.
            let out = &mut acc[len..];
            let span = out.len().min(2 * b - 1);
            match &level.spectrum {
                None => {
                    for (a, xa) in block.iter().enumerate() {
                        if *xa == 0.0 || a >= span {
                            continue;
                        }
                        let end = (span - a).min(b);
                        for (o, wi) in out[a..a + end].iter_mut().zip(&level.segment[..end]) {
                            *o += xa * wi;
                        }
                    }
                }
                Some(sp) => {
                    buffer.clear();
                    buffer.extend(block.iter().map(|&v| Complex64::new(v, 0.0)));
                    buffer.resize(2 * b, Complex64::new(0.0, 0.0));
                    let need = sp.forward.get_inplace_scratch_len();
                    if scratch.len() < need {
                        scratch.resize(need, Complex64::new(0.0, 0.0));
                    }
                    sp.forward
                        .process_with_scratch(buffer, &mut scratch[..need]);
                    for (v, s) in buffer.iter_mut().zip(&sp.values) {
                        *v *= s;
                    }
                    let need = sp.inverse.get_inplace_scratch_len();
                    if scratch.len() < need {
                        scratch.resize(need, Complex64::new(0.0, 0.0));
                    }
                    sp.inverse
                        .process_with_scratch(buffer, &mut scratch[..need]);
                    for (o, v) in out[..span].iter_mut().zip(buffer.iter()) {
                        *o += v.re;
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic pseudo-random sequence in [-1, 1).
    fn noise(n: usize, seed: u64) -> Vec<f64> {
        let mut s = seed;
        (0..n)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
            })
            .collect()
    }

    #[test]
    fn online_sums_equal_the_direct_sums_at_every_step() {
        // Lengths around the block boundaries (32, 256, powers of two) and a kernel with
        // zeros at the start (a delay) and slow decay.
        for &n in &[0usize, 1, 31, 32, 33, 255, 256, 257, 1000, 5000] {
            let mut w = noise(n + 1, 7 + n as u64);
            for (m, v) in w.iter_mut().enumerate() {
                *v *= (-(m as f64) / 400.0).exp();
                if m < 5 {
                    *v = 0.0;
                }
            }
            let x = noise(n + 1, 99);
            let mut c = OnlineConvolution::new(Arc::new(OnlineKernel::new(&w)));
            for k in 0..=n {
                let direct: f64 = (0..k).map(|j| x[j] * w[k - j]).sum();
                let size: f64 = (0..k).map(|j| (x[j] * w[k - j]).abs()).sum();
                let h = c.history();
                // Rounding of FFT sums: a few units of 1e-16 of the sum of |terms| per level.
                assert!(
                    (h - direct).abs() <= 1e-13 * size.max(1e-300),
                    "n {n} k {k}: {h} against {direct}"
                );
                c.push(x[k]);
            }
            // Past the kernel's end: no sum.
            assert_eq!(c.history(), 0.0);
        }
    }

    #[test]
    fn fft_convolution_equals_the_direct_one() {
        // Dense signals take the FFT path (any length above 256), a sparse one the direct
        // path; both against the direct double sum. Terms are below 1 in size and at most
        // 5000 of them: rounding of the FFT stays below 5000 * 1e-15.
        for &n in &[257usize, 1000, 5000] {
            let a = noise(n, 1);
            let b = noise(n, 2);
            let c = convolve(&a, &b);
            for k in [0usize, 1, 17, n / 2, n - 1] {
                let direct: f64 = (0..=k).map(|j| a[j] * b[k - j]).sum();
                assert!((c[k] - direct).abs() < 1e-11, "{n} {k}: {} {direct}", c[k]);
            }
        }
        let mut a = vec![0.0; 20_000];
        a[3] = 1.5;
        a[12_000] = -2.0;
        let b = noise(20_000, 3);
        let c = convolve(&a, &b);
        for k in [0usize, 3, 11_999, 12_000, 19_999] {
            let direct: f64 = (0..=k).map(|j| a[j] * b[k - j]).sum();
            assert_eq!(c[k], direct, "{k}");
        }
        // A held signal of three levels: by the running sums of `b` (rounding of sums of
        // up to 20 000 terms below 1: 1e-11).
        let a: Vec<f64> = (0..20_000)
            .map(|j| match j {
                0..=99 => 0.0,
                100..=9_999 => 2.0,
                _ => -1.0,
            })
            .collect();
        let c = convolve(&a, &b);
        for k in [0usize, 100, 5_000, 10_000, 19_999] {
            let direct: f64 = (0..=k).map(|j| a[j] * b[k - j]).sum();
            assert!((c[k] - direct).abs() < 1e-11, "{k}: {} {direct}", c[k]);
        }
    }
}
