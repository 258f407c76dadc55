//! The dual-branch hybrid attention encoder (section IV.B.b): per layer, multi-head
//! self-attention and Causal-Graph Attention on the same input, mixed by a learned convex
//! combination, then residual + BatchNorm, a feed-forward block, residual + BatchNorm
//! (or LayerNorm in both places, [`EncoderNorm::Layer`]).

use burn::module::Param;
use burn::nn::{BatchNorm, BatchNormConfig, LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::{relu, softmax};
use serde::{Deserialize, Serialize};

use super::attention::{Attention, AttentionConfig};
use super::features::CausalOperators;

/// Configuration of [`CausalGraphAttention`].
#[derive(Config, Debug)]
pub struct CausalGraphAttentionConfig {
    /// Embedding width `d_h`.
    pub d_model: usize,
    /// Number of hops `R`; the module has `2R` channels.
    pub max_hops: usize,
    /// The channel logits are this factor times the stored parameter (see
    /// [`super::PolicyConfig::logit_scale`]). Default 1: the paper's logits.
    #[config(default = 1.0)]
    pub logit_scale: f64,
}

impl CausalGraphAttentionConfig {
    pub fn init(&self, device: &Device) -> CausalGraphAttention {
        let channels = 2 * self.max_hops;
        CausalGraphAttention {
            // One projection for all 2R channels: W_succ^r and W_pred^r side by side.
            project: LinearConfig::new(self.d_model, channels * self.d_model).with_bias(false).init(device),
            combine: LinearConfig::new(self.d_model, self.d_model).with_bias(false).init(device),
            alpha: Param::from_tensor(Tensor::zeros([channels], device)),
            logit_scale: self.logit_scale,
            channels,
            d_model: self.d_model,
        }
    }
}

/// Causal-Graph Attention, equations (4) and (5): each of the `2R` channels projects the
/// embeddings with its own matrix and propagates them with its operator (the successor
/// operator `Ẽ_r` or the predecessor operator `Ẽ_rᵀ`); the channels are fused with the
/// weights `softmax(alpha)` and the sum is projected by `W_co`.
#[derive(Module, Debug)]
pub struct CausalGraphAttention {
    project: Linear,
    combine: Linear,
    /// The learned channel logits `alpha^(l)` divided by `logit_scale`, in operator order
    /// `[succ_1, pred_1, succ_2, pred_2, ...]`.
    alpha: Param<Tensor<1>>,
    logit_scale: f64,
    channels: usize,
    d_model: usize,
}

/// The output of [`CausalGraphAttention::forward`].
#[derive(Debug, Clone)]
pub struct CgaOutput {
    /// `[batch, nodes, d_model]`
    pub output: Tensor<3>,
    /// The norm of each channel's message at each node, `[batch, 2R, nodes]`.
    pub message_norms: Tensor<3>,
}

impl CausalGraphAttention {
    /// The channel weights `softmax(alpha)`, `[2R]`.
    pub fn channel_weights(&self) -> Tensor<1> {
        softmax(self.alpha.val().mul_scalar(self.logit_scale), 0)
    }

    /// # Shapes
    /// - nodes: `[batch, nodes, d_model]`
    /// - operators: `[batch, 2R, nodes, nodes]`, sparse
    pub fn forward(&self, nodes: Tensor<3>, operators: &CausalOperators) -> CgaOutput {
        let [batch, n, d] = nodes.dims();
        let messages = self
            .project
            .forward(nodes)
            .reshape([batch, n, self.channels, d])
            .swap_dims(1, 2)
            .reshape([batch * self.channels * n, d]);
        let propagated = operators.propagate(messages).reshape([batch, self.channels, n, d]);
        let message_norms = propagated.clone().detach().square().sum_dim(3).sqrt().reshape([batch, self.channels, n]);
        let weights = self.channel_weights().reshape([1, self.channels, 1, 1]);
        let fused = propagated.mul(weights).sum_dim(1).reshape([batch, n, d]);
        CgaOutput { output: self.combine.forward(fused), message_norms }
    }
}

/// How an encoder layer normalizes its two residual sums.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EncoderNorm {
    /// The paper's BatchNorm: each feature normalized over the batch's nodes in training
    /// and with running statistics at inference, statistics that belong to the training
    /// distribution (and count the padding nodes of a batch of mixed sizes).
    #[default]
    Batch,
    /// Beyond the paper: LayerNorm, each node normalized over its own features, the same
    /// in training and at inference and for any instance.
    Layer,
}

/// Configuration of [`EncoderLayer`].
#[derive(Config, Debug)]
pub struct EncoderLayerConfig {
    /// Embedding width `d_h`. Default 128.
    #[config(default = 128)]
    pub d_model: usize,
    /// Attention heads. Default 8.
    #[config(default = 8)]
    pub n_heads: usize,
    /// Hidden width of the feed-forward block. Default 512.
    #[config(default = 512)]
    pub d_ff: usize,
    /// Hops `R` of the causal channels; `None` leaves the CGA branch out (MHA only).
    pub max_hops: Option<usize>,
    /// The CGA channel logits and the MixConnection logits are this factor times their
    /// stored parameters (see [`super::PolicyConfig::logit_scale`]). Default 1.
    #[config(default = 1.0)]
    pub logit_scale: f64,
    /// The normalization after each residual connection. Default BatchNorm, the paper's.
    #[config(default = "EncoderNorm::Batch")]
    pub norm: EncoderNorm,
}

impl EncoderLayerConfig {
    pub fn init(&self, device: &Device) -> EncoderLayer {
        let batch = || (self.norm == EncoderNorm::Batch).then(|| BatchNormConfig::new(self.d_model).init(device));
        let layer = || (self.norm == EncoderNorm::Layer).then(|| LayerNormConfig::new(self.d_model).init(device));
        EncoderLayer {
            attention: AttentionConfig::new(self.d_model, self.n_heads).init(device),
            cga: self.max_hops.map(|r| {
                CausalGraphAttentionConfig::new(self.d_model, r).with_logit_scale(self.logit_scale).init(device)
            }),
            beta: Param::from_tensor(Tensor::zeros([2], device)),
            logit_scale: self.logit_scale,
            norm_mix: batch(),
            layer_norm_mix: layer(),
            feed_forward_in: LinearConfig::new(self.d_model, self.d_ff).init(device),
            feed_forward_out: LinearConfig::new(self.d_ff, self.d_model).init(device),
            norm_feed_forward: batch(),
            layer_norm_feed_forward: layer(),
        }
    }
}

/// One encoder layer, equations (6) to (8).
///
/// Of each pair of norms exactly one is present, as [`EncoderLayerConfig::norm`] says; the
/// BatchNorms keep their field names so that model files from before LayerNorm load.
#[derive(Module, Debug)]
pub struct EncoderLayer {
    attention: Attention,
    cga: Option<CausalGraphAttention>,
    /// The MixConnection logits `beta^(l) = [beta_m, beta_c]` divided by `logit_scale`.
    beta: Param<Tensor<1>>,
    logit_scale: f64,
    norm_mix: Option<BatchNorm>,
    layer_norm_mix: Option<LayerNorm>,
    feed_forward_in: Linear,
    feed_forward_out: Linear,
    norm_feed_forward: Option<BatchNorm>,
    layer_norm_feed_forward: Option<LayerNorm>,
}

/// What an encoder layer exposes for inspection.
#[derive(Debug, Clone)]
pub struct LayerInspection {
    /// MHA weights per head, `[batch, heads, nodes, nodes]`.
    pub attention: Tensor<4>,
    /// `softmax(alpha)`, `[2R]` (absent without CGA).
    pub channel_weights: Option<Tensor<1>>,
    /// `softmax(beta)` = `[mha, cga]` (absent without CGA).
    pub mix: Option<Tensor<1>>,
    /// Per-channel CGA message norms, `[batch, 2R, nodes]` (absent without CGA).
    pub message_norms: Option<Tensor<3>>,
}

/// BatchNorm over the feature axis of `[batch, nodes, features]`: burn's BatchNorm takes
/// the features on axis 1.
pub(crate) fn batch_norm_features(norm: &BatchNorm, x: Tensor<3>) -> Tensor<3> {
    norm.forward(x.swap_dims(1, 2)).swap_dims(1, 2)
}

/// The norm that is present of a layer's pair, applied to `[batch, nodes, features]`.
fn normalize(batch: &Option<BatchNorm>, layer: &Option<LayerNorm>, x: Tensor<3>) -> Tensor<3> {
    match (batch, layer) {
        (Some(norm), _) => batch_norm_features(norm, x),
        (None, Some(norm)) => norm.forward(x),
        (None, None) => x,
    }
}

impl EncoderLayer {
    /// # Shapes
    /// - nodes: `[batch, nodes, d_model]`
    /// - operators: `[batch, 2R, nodes, nodes]` (ignored without CGA)
    /// - padding: `[batch, nodes]`, true for padding nodes
    pub fn forward(
        &self,
        nodes: Tensor<3>,
        operators: Option<&CausalOperators>,
        padding: Option<Tensor<2, Bool>>,
    ) -> (Tensor<3>, LayerInspection) {
        let mha = self.attention.forward(nodes.clone(), nodes.clone(), padding);
        let (mixed, channel_weights, mix, message_norms) = match (&self.cga, operators) {
            (Some(cga), Some(operators)) => {
                let causal = cga.forward(nodes.clone(), operators);
                let mix = softmax(self.beta.val().mul_scalar(self.logit_scale), 0);
                let m = mix.clone().slice([0..1]).reshape([1, 1, 1]);
                let c = mix.clone().slice([1..2]).reshape([1, 1, 1]);
                let mixed = mha.context.mul(m).add(causal.output.mul(c));
                (mixed, Some(cga.channel_weights()), Some(mix), Some(causal.message_norms))
            }
            _ => (mha.context, None, None, None),
        };
        let nodes = normalize(&self.norm_mix, &self.layer_norm_mix, nodes.add(mixed));
        let hidden = self.feed_forward_out.forward(relu(self.feed_forward_in.forward(nodes.clone())));
        let nodes = normalize(&self.norm_feed_forward, &self.layer_norm_feed_forward, nodes.add(hidden));
        (nodes, LayerInspection { attention: mha.weights, channel_weights, mix, message_norms })
    }
}

/// Configuration of [`Encoder`].
#[derive(Config, Debug)]
pub struct EncoderConfig {
    /// The layer configuration, shared by all layers.
    pub layer: EncoderLayerConfig,
    /// Number of layers `L`. Default 3.
    #[config(default = 3)]
    pub n_layers: usize,
    /// Input features per node: x, y and reward. Default 3.
    #[config(default = 3)]
    pub d_input: usize,
}

impl EncoderConfig {
    pub fn init(&self, device: &Device) -> Encoder {
        Encoder {
            embedding: LinearConfig::new(self.d_input, self.layer.d_model).init(device),
            layers: (0..self.n_layers).map(|_| self.layer.init(device)).collect(),
        }
    }
}

/// The encoder: a linear input embedding and `L` layers.
#[derive(Module, Debug)]
pub struct Encoder {
    embedding: Linear,
    layers: Vec<EncoderLayer>,
}

impl Encoder {
    /// Changes the factor of the CGA channel logits and the MixConnection logits to
    /// `logit_scale`, dividing the stored parameters so that the network computes what it
    /// computed before.
    pub(crate) fn set_logit_scale(&mut self, logit_scale: f64) {
        for layer in &mut self.layers {
            let factor = layer.logit_scale / logit_scale;
            if factor == 1.0 {
                continue;
            }
            // A new leaf with the rescaled values: a parameter must not carry the graph
            // of the product, whose tape the first backward pass would consume.
            let rescale = |logits: Tensor<1>| {
                let (tracked, device) = (logits.is_require_grad(), logits.device());
                let values: Vec<f32> =
                    logits.into_data().iter::<f32>().map(|x| (f64::from(x) * factor) as f32).collect();
                let logits = Tensor::<1>::from_data(TensorData::new(values.clone(), [values.len()]), &device);
                if tracked {
                    logits.require_grad()
                } else {
                    logits
                }
            };
            layer.logit_scale = logit_scale;
            layer.beta = layer.beta.clone().map(rescale);
            if let Some(cga) = &mut layer.cga {
                cga.logit_scale = logit_scale;
                cga.alpha = cga.alpha.clone().map(rescale);
            }
        }
    }

    /// Each layer's channel weights `softmax(alpha)`, `[2R]` (none without CGA).
    pub fn channel_weights(&self) -> Vec<Tensor<1>> {
        self.layers.iter().filter_map(|layer| layer.cga.as_ref().map(CausalGraphAttention::channel_weights)).collect()
    }

    /// Each layer's MHA/CGA mix `softmax(beta)` = `[mha, cga]`, `[2]` (none without CGA).
    pub fn mixes(&self) -> Vec<Tensor<1>> {
        self.layers
            .iter()
            .filter(|layer| layer.cga.is_some())
            .map(|layer| softmax(layer.beta.val().mul_scalar(layer.logit_scale), 0))
            .collect()
    }

    /// Every BatchNorm of the encoder, layer by layer, in forward order (none with
    /// [`EncoderNorm::Layer`]).
    pub(crate) fn batch_norms_mut(&mut self) -> impl Iterator<Item = &mut BatchNorm> {
        self.layers.iter_mut().flat_map(|layer| [layer.norm_mix.as_mut(), layer.norm_feed_forward.as_mut()]).flatten()
    }

    /// # Shapes
    /// - features: `[batch, nodes, d_input]`
    /// - operators: `[batch, 2R, nodes, nodes]`
    /// - padding: `[batch, nodes]`
    /// - output: `[batch, nodes, d_model]`, and one inspection per layer
    pub fn forward(
        &self,
        features: Tensor<3>,
        operators: Option<&CausalOperators>,
        padding: Option<Tensor<2, Bool>>,
    ) -> (Tensor<3>, Vec<LayerInspection>) {
        let mut nodes = self.embedding.forward(features);
        let mut inspections = Vec::with_capacity(self.layers.len());
        for layer in &self.layers {
            let (next, inspection) = layer.forward(nodes, operators, padding.clone());
            nodes = next;
            inspections.push(inspection);
        }
        (nodes, inspections)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generator::{generate, GeneratorConfig, Structure};
    use crate::instance::Instance;
    use crate::model::features::node_inputs;
    use crate::model::{store, PolicyConfig, PolicyNetwork, Variant};

    /// The embeddings of the first instance's nodes when it is encoded alone and when it
    /// is padded in a batch beside a larger instance, on `device` (on an autodiff device
    /// BatchNorm takes its training path and normalizes with the batch's statistics).
    fn alone_and_in_a_batch(network: &PolicyNetwork, config: &PolicyConfig, device: &Device) -> (Vec<f32>, Vec<f32>) {
        let small = generate(&GeneratorConfig::new(Structure::Mixed, 6, 2, 1.6), 3, 0).unwrap();
        let large = generate(&GeneratorConfig::new(Structure::LongChain, 14, 2, 1.6), 3, 1).unwrap();
        let encode = |batch: &[&Instance]| -> Vec<f32> {
            let nodes = batch.iter().map(|i| i.num_nodes()).max().unwrap();
            let inputs = node_inputs(batch, None, config.channel_hops(), nodes, device);
            let (encoded, _) =
                network.encoder.forward(inputs.features, inputs.operators.as_ref(), Some(inputs.padding));
            let n = small.num_nodes();
            encoded.slice([0..1, 0..n]).into_data().iter::<f32>().collect()
        };
        (encode(&[&small]), encode(&[&small, &large]))
    }

    /// With LayerNorm an instance's embeddings do not depend on what else is in its batch,
    /// even in training; with the paper's BatchNorm they do, which is what LayerNorm is for.
    #[test]
    fn layer_norm_encodes_an_instance_alike_in_any_batch() {
        let device = Device::flex().autodiff();
        let small = PolicyConfig::variant(Variant::C2tJa).with_d_model(16).with_n_heads(2).with_d_ff(32);
        for (norm, independent) in [(EncoderNorm::Layer, true), (EncoderNorm::Batch, false)] {
            let config = small.clone().with_encoder_norm(Some(norm));
            let network = config.init(&device).unwrap();
            let (alone, batched) = alone_and_in_a_batch(&network, &config, &device);
            let gap = alone.iter().zip(&batched).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
            assert_eq!(gap < 1e-4, independent, "{norm:?}: largest difference {gap}");
        }
    }

    /// A LayerNorm network saves and loads as itself and holds no BatchNorm; a header
    /// without the field builds the paper's BatchNorm.
    #[test]
    fn a_layer_norm_model_file_loads_as_saved() {
        let device = Device::flex();
        let config = PolicyConfig::variant(Variant::C2tJa)
            .with_d_model(16)
            .with_n_heads(2)
            .with_d_ff(32)
            .with_encoder_norm(Some(EncoderNorm::Layer));
        let mut network = config.init(&device).unwrap();
        assert_eq!(network.encoder.batch_norms_mut().count(), 0);
        let bytes = store::to_bytes(&config, &network, Default::default()).unwrap();
        let (header, mut loaded) = store::from_bytes(&bytes, &device).unwrap();
        assert_eq!(header.config, config);
        assert_eq!(loaded.encoder.batch_norms_mut().count(), 0);
        assert_eq!(alone_and_in_a_batch(&network, &config, &device), alone_and_in_a_batch(&loaded, &config, &device));
        let json = serde_json::to_value(PolicyConfig::variant(Variant::C2tJa)).unwrap();
        let mut old = json.as_object().unwrap().clone();
        old.remove("encoder_norm");
        let old: PolicyConfig = serde_json::from_value(serde_json::Value::Object(old)).unwrap();
        assert_eq!(old.init(&device).unwrap().encoder.batch_norms_mut().count(), 6);
    }
}
