//! Plain-`f32` loops for the computations done on the host rather than in burn: the
//! decoder's inference rounds ([`super::decode`]) and the attention softmax of inference on
//! the CPU ([`super::attention`]).
//!
//! The loops run along contiguous rows, so compilers vectorize them without reordering any
//! sum; nothing here fuses a multiply with an add, and `exp` is computed in Rust, so the
//! numbers are the same natively and in wasm, and the same with [`wide`] as without it.

use burn::prelude::*;

/// `y += a x`.
#[inline(always)]
pub(crate) fn axpy(y: &mut [f32], a: f32, x: &[f32]) {
    for (y, x) in y.iter_mut().zip(x) {
        *y += a * x;
    }
}

/// `a · b`, summed in eight interleaved partial sums, then the rest in order.
#[inline(always)]
pub(crate) fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    for (x, y) in a.chunks_exact(8).zip(b.chunks_exact(8)) {
        for l in 0..8 {
            acc[l] += x[l] * y[l];
        }
    }
    let done = a.len() / 8 * 8;
    let mut tail = 0.0f32;
    for (x, y) in a[done..].iter().zip(&b[done..]) {
        tail += x * y;
    }
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])) + tail
}

/// `e^x` within two ulps of the correctly rounded value (Cephes' `expf`: `x = n ln 2 + r`,
/// a degree-5 polynomial in `r`, then `2^n` from the exponent bits), for `x` at most 88;
/// zero below -87. Basic arithmetic without branches, so a loop of it vectorizes, and the
/// same bits on every platform.
#[inline(always)]
pub(crate) fn exp(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const ROUND: f32 = 12_582_912.0; // 1.5 * 2^23: adding it rounds to an integer.
    let clamped = x.clamp(-87.0, 88.0);
    let shifted = clamped * LOG2E + ROUND;
    let n = shifted - ROUND;
    let r = clamped - n * 0.693_359_4 - n * -2.121_944_4e-4;
    let p =
        ((((1.987_569_1e-4 * r + 1.398_2e-3) * r + 8.333_452e-3) * r + 4.166_579_6e-2) * r + 0.166_666_65) * r + 0.5;
    let p = p * r * r + r + 1.0;
    let scale = f32::from_bits((shifted.to_bits().wrapping_sub(ROUND.to_bits()).wrapping_add(127)) << 23);
    let keep = if x >= -87.0 { 1.0 } else { 0.0 };
    p * scale * keep
}

/// Softmax in place: `exp(x - max) / sum`, the maximum and the sum taken in eight
/// interleaved lanes as [`dot`] does (a chain of one add after another would wait on each
/// add in turn).
#[inline(always)]
pub(crate) fn softmax(x: &mut [f32]) {
    let done = x.len() / 8 * 8;
    let mut lanes = [f32::NEG_INFINITY; 8];
    for chunk in x.chunks_exact(8) {
        for l in 0..8 {
            lanes[l] = if chunk[l] > lanes[l] { chunk[l] } else { lanes[l] };
        }
    }
    let max = x[done..].iter().fold(lanes.iter().fold(f32::NEG_INFINITY, |m, &v| m.max(v)), |m, &v| m.max(v));
    for v in x.iter_mut() {
        *v = exp(*v - max);
    }
    let mut acc = [0.0f32; 8];
    for chunk in x.chunks_exact(8) {
        for l in 0..8 {
            acc[l] += chunk[l];
        }
    }
    let tail: f32 = x[done..].iter().sum();
    let sum = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])) + tail;
    for v in x.iter_mut() {
        *v /= sum;
    }
}

/// Defines a function whose body is compiled for the widest vectors the CPU has (AVX2 on
/// x86-64 where the CPU has it, chosen when called), with the same results as without: the
/// loops above neither fuse nor reorder, so only how many lanes each instruction covers
/// changes. What the body calls must be `#[inline(always)]` to be compiled so.
macro_rules! wide {
    ($(#[$meta:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? $body:block) => {
        $(#[$meta])*
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[inline(always)]
            fn body($($arg: $ty),*) $(-> $ret)? $body
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2")]
                unsafe fn avx2($($arg: $ty),*) $(-> $ret)? {
                    body($($arg),*)
                }
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: the CPU has AVX2, the only feature `avx2` is compiled with.
                    return unsafe { avx2($($arg),*) };
                }
            }
            body($($arg),*)
        }
    };
}
pub(crate) use wide;

/// Whether burn computes on `device` on this CPU and without autodiff, where reading a
/// tensor back is a copy: there the attention softmax runs on the host.
pub(crate) fn on_host(device: &Device) -> bool {
    !device.is_autodiff() && *device == Device::flex()
}

/// The attention weights `softmax(scores / divisor)` along the last axis, with the source
/// positions `masked` shows scored [`MASKED`](super::attention::MASKED) before the softmax,
/// computed on the host: the arithmetic of burn's `div_scalar`, `mask_fill` and `softmax`
/// with `exp` from [`exp`], one pass per row, in wide vectors.
///
/// # Shapes
/// - scores: `[batch, heads, targets, sources]`
/// - masked: `[batch, targets, sources]`, or `[batch, 1, sources]` for every target alike
pub(crate) fn attention_weights(scores: Tensor<4>, divisor: f32, masked: Option<Tensor<3, Bool>>) -> Tensor<4> {
    let ([batch, heads, targets, sources], device) = (scores.dims(), scores.device());
    let mask_rows = masked.as_ref().map_or(1, |m| m.dims()[1]);
    // A float tensor of burn's CPU backend reads back as `f32`, and a bool one as `bool`.
    let mut values = scores.into_data().try_into_vec::<f32>().expect("flex's float tensors hold f32");
    let masked = masked.map(|m| m.into_data().try_into_vec::<bool>().expect("flex's bool tensors read back as bool"));
    let shape = RowShape { sources, heads, targets, mask_rows };
    scaled_softmax_rows(&mut values, shape, divisor, masked.as_deref());
    Tensor::from_data(TensorData::new(values, [batch, heads, targets, sources]), &device)
}

/// The shape of [`attention_weights`]'s rows and of their mask.
#[derive(Clone, Copy)]
struct RowShape {
    sources: usize,
    heads: usize,
    targets: usize,
    /// `targets`, or 1 where every target has the same mask.
    mask_rows: usize,
}

impl RowShape {
    /// The mask row of score row `r` (rows are `[batch, heads, targets]` flattened).
    #[inline(always)]
    fn mask_row(&self, r: usize) -> usize {
        let (b, t) = (r / (self.heads * self.targets), r % self.targets);
        b * self.mask_rows + if self.mask_rows == 1 { 0 } else { t }
    }
}

wide! {
    /// [`attention_weights`]'s rows, `[batch, heads, targets, sources]` flattened; `masked`
    /// is `[batch, shape.mask_rows, sources]`.
    fn scaled_softmax_rows(values: &mut [f32], shape: RowShape, divisor: f32, masked: Option<&[bool]>) {
        let sources = shape.sources;
        for (r, row) in values.chunks_exact_mut(sources).enumerate() {
            match masked {
                Some(masked) => {
                    let m = shape.mask_row(r);
                    for (x, &m) in row.iter_mut().zip(&masked[m * sources..(m + 1) * sources]) {
                        let scaled = *x / divisor;
                        *x = if m { super::attention::MASKED } else { scaled };
                    }
                }
                None => row.iter_mut().for_each(|x| *x /= divisor),
            }
            softmax(row);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The host's `exp` is within two ulps of `libm`'s across the range softmax uses, and
    /// zero far below it.
    #[test]
    fn exp_is_within_two_ulps_of_libm() {
        let mut x = -87.0f32;
        while x <= 10.0 {
            let (ours, reference) = (exp(x), libm::expf(x));
            let ulps = (ours.to_bits() as i64 - reference.to_bits() as i64).abs();
            assert!(ulps <= 2, "exp({x}) = {ours}, libm {reference}: {ulps} ulps apart");
            x += 0.0137;
        }
        assert_eq!(exp(-100.0), 0.0);
        assert_eq!(exp(f32::NEG_INFINITY), 0.0);
        assert_eq!(exp(0.0), 1.0);
    }

    fn run(x: &[f32], y: &[f32]) -> (Vec<f32>, Vec<f32>, f32) {
        let mut s = x.to_vec();
        softmax(&mut s);
        let mut z = y.to_vec();
        axpy(&mut z, 0.37, x);
        (s, z, dot(x, y))
    }

    wide! {
        fn run_wide(x: &[f32], y: &[f32]) -> (Vec<f32>, Vec<f32>, f32) {
            run(x, y)
        }
    }

    /// The loops give the same bits in wide vectors as without them.
    #[test]
    fn wide_vectors_change_no_bit() {
        let x: Vec<f32> = (0..203).map(|i| ((i * 37 % 101) as f32 - 50.0) / 7.0).collect();
        let y: Vec<f32> = (0..203).map(|i| ((i * 53 % 89) as f32 - 44.0) / 9.0).collect();
        let bits = |v: &[f32]| v.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        let (narrow, wide) = (run(&x, &y), run_wide(&x, &y));
        assert_eq!(bits(&narrow.0), bits(&wide.0));
        assert_eq!(bits(&narrow.1), bits(&wide.1));
        assert_eq!(narrow.2.to_bits(), wide.2.to_bits());
    }

    /// The host's attention weights are burn's `div_scalar`, `mask_fill` and `softmax` to
    /// rounding, without a mask, with one for every target alike and with one per target,
    /// fully masked rows included.
    #[test]
    fn host_attention_weights_are_burns() {
        let device = Device::flex();
        let [batch, heads, targets, sources] = [2, 3, 4, 5];
        let values: Vec<f32> =
            (0..batch * heads * targets * sources).map(|i| ((i * 29 % 97) as f32 - 48.0) / 5.0).collect();
        let scores = Tensor::<4>::from_data(TensorData::new(values, [batch, heads, targets, sources]), &device);
        let mut shared = vec![false; batch * sources];
        shared[1] = true;
        shared[3] = true;
        shared[sources..].fill(true);
        let mut per_target: Vec<bool> = (0..batch * targets * sources).map(|i| (i * 7 % 5) < 2).collect();
        per_target[sources..2 * sources].fill(true);
        for masked in [None, Some((shared, 1)), Some((per_target, targets))] {
            let masked = masked
                .map(|(m, rows)| Tensor::<3, Bool>::from_data(TensorData::new(m, [batch, rows, sources]), &device));
            let ours =
                attention_weights(scores.clone(), 4.0, masked.clone()).into_data().try_into_vec::<f32>().unwrap();
            let mut reference = scores.clone().div_scalar(4.0);
            if let Some(masked) = masked {
                let rows = masked.dims()[1];
                let masked = masked.reshape([batch, 1, rows, sources]).repeat_dim(1, heads);
                let masked = if rows == targets { masked } else { masked.repeat_dim(2, targets) };
                reference = reference.mask_fill(masked, super::super::attention::MASKED);
            }
            let reference = burn::tensor::activation::softmax(reference, 3).into_data().try_into_vec::<f32>().unwrap();
            for (a, b) in ours.iter().zip(&reference) {
                assert!((a - b).abs() <= 1e-6 * b.abs().max(1e-3), "{a} against {b}");
            }
        }
    }
}
