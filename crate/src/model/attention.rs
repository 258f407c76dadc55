//! Multi-head attention whose keys and values can be projected once and reused.
//!
//! burn's own `MultiHeadAttention` projects keys and values on every call. The decoder
//! attends to the same node embeddings in every round of an episode, so projecting them
//! once per episode saves two `d x d` products per node and round; this module is the
//! same computation split into [`Attention::keys_values`] and [`Attention::attend`].
//!
//! On the CPU without autodiff (inference), the scores' scaling, masking and softmax run
//! on the host in one pass per row ([`super::kernels::attention_weights`]), with a `exp`
//! that vectorizes: flex's softmax calls a scalar `exp` per element.

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::softmax;

use super::kernels;

/// Configuration of [`Attention`].
#[derive(Config, Debug)]
pub struct AttentionConfig {
    /// Width of queries, keys, values and output.
    pub d_model: usize,
    /// Number of heads; must divide `d_model`.
    pub n_heads: usize,
}

impl AttentionConfig {
    /// Builds the module with freshly initialized weights.
    pub fn init(&self, device: &Device) -> Attention {
        let linear = || LinearConfig::new(self.d_model, self.d_model).init(device);
        Attention {
            query: linear(),
            key: linear(),
            value: linear(),
            output: linear(),
            n_heads: self.n_heads,
            d_head: self.d_model / self.n_heads,
        }
    }
}

/// Scaled dot-product attention with `n_heads` heads (Vaswani et al.).
#[derive(Module, Debug)]
pub struct Attention {
    query: Linear,
    key: Linear,
    value: Linear,
    output: Linear,
    n_heads: usize,
    d_head: usize,
}

/// Keys and values projected from a source sequence, split into heads.
#[derive(Debug, Clone)]
pub struct KeyValues {
    /// `[batch, heads, source, d_head]`
    keys: Tensor<4>,
    /// `[batch, heads, source, d_head]`
    values: Tensor<4>,
}

impl KeyValues {
    /// Each batch element `times` times in a row: element `b` becomes elements
    /// `b * times .. (b + 1) * times`.
    pub fn repeat_each(&self, times: usize) -> Self {
        KeyValues { keys: repeat_each(self.keys.clone(), times), values: repeat_each(self.values.clone(), times) }
    }

    /// The keys and the values, each `[batch, heads, source, d_head]`.
    pub(crate) fn parts(&self) -> (Tensor<4>, Tensor<4>) {
        (self.keys.clone(), self.values.clone())
    }
}

/// `[batch, heads, source, d_head]` with each batch element `times` times in a row.
fn repeat_each(x: Tensor<4>, times: usize) -> Tensor<4> {
    let [batch, heads, source, d_head] = x.dims();
    x.reshape([batch, 1, heads * source * d_head]).repeat_dim(1, times).reshape([batch * times, heads, source, d_head])
}

/// What one attention call returns.
#[derive(Debug, Clone)]
pub struct AttentionOutput {
    /// `[batch, target, d_model]`
    pub context: Tensor<3>,
    /// Attention weights, `[batch, heads, target, source]`.
    pub weights: Tensor<4>,
}

/// The score given to masked pairs before the softmax: far below any real score, yet
/// finite, so that a fully masked row cannot produce NaN.
pub(crate) const MASKED: f32 = -1.0e9;

impl Attention {
    /// The projections of queries, keys, values and output, in that order.
    pub(crate) fn projections(&self) -> [&Linear; 4] {
        [&self.query, &self.key, &self.value, &self.output]
    }

    /// The number of heads.
    pub(crate) fn n_heads(&self) -> usize {
        self.n_heads
    }

    fn split_heads(&self, x: Tensor<3>) -> Tensor<4> {
        let [batch, length, _] = x.dims();
        x.reshape([batch, length, self.n_heads, self.d_head]).swap_dims(1, 2)
    }

    /// Projects a source sequence into keys and values.
    ///
    /// # Shapes
    /// - source: `[batch, source, d_model]`
    pub fn keys_values(&self, source: Tensor<3>) -> KeyValues {
        KeyValues {
            keys: self.split_heads(self.key.forward(source.clone())),
            values: self.split_heads(self.value.forward(source)),
        }
    }

    /// Attends from `target` to projected keys and values.
    ///
    /// # Shapes
    /// - target: `[batch, target, d_model]`
    /// - masked: `[batch, target, source]`, or `[batch, 1, source]` for every target alike;
    ///   true where a source position must be ignored
    /// - output: see [`AttentionOutput`]
    pub fn attend(&self, target: Tensor<3>, source: &KeyValues, masked: Option<Tensor<3, Bool>>) -> AttentionOutput {
        let [batch, length, d_model] = target.dims();
        let query = self.split_heads(self.query.forward(target));
        let scores = query.matmul(source.keys.clone().swap_dims(2, 3));
        let divisor = (self.d_head as f32).sqrt();
        let weights = if kernels::on_host(&scores.device()) {
            kernels::attention_weights(scores, divisor, masked)
        } else {
            let mut scores = scores.div_scalar(divisor);
            if let Some(masked) = masked {
                let [_, heads, _, sources] = scores.dims();
                let [_, rows, _] = masked.dims();
                let masked = masked.reshape([batch, 1, rows, sources]).repeat_dim(1, heads);
                let masked = if rows == length { masked } else { masked.repeat_dim(2, length) };
                scores = scores.mask_fill(masked, MASKED);
            }
            softmax(scores, 3)
        };
        let context = weights.clone().matmul(source.values.clone()).swap_dims(1, 2).reshape([batch, length, d_model]);
        AttentionOutput { context: self.output.forward(context), weights }
    }

    /// Self- or cross-attention in one call.
    ///
    /// # Shapes
    /// - target: `[batch, target, d_model]`
    /// - source: `[batch, source, d_model]`
    /// - masked: `[batch, source]`
    pub fn forward(&self, target: Tensor<3>, source: Tensor<3>, masked: Option<Tensor<2, Bool>>) -> AttentionOutput {
        let kv = self.keys_values(source);
        let masked = masked.map(|m| {
            let [batch, sources] = m.dims();
            m.reshape([batch, 1, sources])
        });
        self.attend(target, &kv, masked)
    }
}
