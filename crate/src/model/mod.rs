//! The C2T-JA policy network of section IV.B, its variants, decoding, and weights.
//!
//! The network has no backend type parameter: burn 0.22 picks the backend at run time
//! from the [`Device`] (flex on the CPU, wgpu for GPUs and WebGPU), so the same code runs
//! natively, on a GPU and in the browser.
//!
//! - [`encoder`]: input embedding and the dual-branch (MHA + CGA) layers.
//! - [`decoder`]: UAV embeddings, PHA, team self-attention, cross-attention, logits.
//! - [`features`]: instances and MDP states turned into input tensors.
//! - [`decode`]: joint allocation round by round, greedy or sampled, with the core's MDP
//!   as the environment; best-of-N and the 8 symmetries of the square.
//! - [`store`]: saving and loading a model with its configuration.
//! - [`tensor_env`]: the MDP for a whole batch on tensors, for decoding on the device.
//! - [`calibrate`]: BatchNorm statistics for inference, recomputed as plain means.
//! - [`average`]: a moving average of a network's weights over training steps.
//! - [`backend`]: the device of a native run (the CPU, or a GPU through wgpu).
//! - `kernels`: plain-`f32` loops for what runs on the host (the decoder's inference
//!   rounds, the attention softmax of inference on the CPU).

pub mod attention;
pub mod average;
pub mod backend;
pub mod calibrate;
pub mod decode;
pub mod decoder;
pub mod encoder;
pub mod error;
pub mod features;
pub(crate) mod kernels;
pub mod store;
pub mod tensor_env;

/// The device a network computes on (burn's; the backend is chosen at run time).
pub use burn::prelude::Device;
use burn::prelude::*;

use decoder::{Decoder, DecoderConfig, EncodedNodes, RoundInputs, RoundOutputs};
pub use encoder::EncoderNorm;
use encoder::{Encoder, EncoderConfig, EncoderLayerConfig, LayerInspection};
use features::NodeInputs;

crate::names::named! {
    /// The network variants of the paper's comparison and ablation. In files and on the
    /// command line a variant is its name.
    pub enum Variant as "model variant" {
        /// The full model.
        C2tJa = "c2t-ja",
        /// The attention-model baseline adapted to joint allocation: MHA-only encoder, no
        /// causal channels, no PHA; the same masks and joint decoding.
        AmJoint = "am-joint",
        /// Without Causal-Graph Attention: the MHA branch only, PHA kept.
        NoCga = "no-cga",
        /// Without Prospective History Attention: no history context.
        NoPha = "no-pha",
        /// Without the causal extension: `R = 1`, direct dependencies only.
        NoCe = "no-ce",
    }
}

/// Why a network configuration cannot build a network.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    #[error("d_model ({d_model}) must be a positive multiple of n_heads ({n_heads})")]
    Heads { d_model: usize, n_heads: usize },
    #[error("n_layers, d_ff and max_hops must be positive")]
    ZeroSize,
    #[error("tanh_clip ({0}) must be finite and positive")]
    TanhClip(f64),
    #[error("logit_scale ({0}) must be finite and positive")]
    LogitScale(f64),
    #[error("density_prior needs distance_prior: it adds to the distance prior's score")]
    DensityWithoutDistance,
}

/// Configuration of [`PolicyNetwork`]; the defaults are the paper's.
#[derive(Config, Debug, PartialEq)]
pub struct PolicyConfig {
    /// Embedding width `d_h`. Default 128.
    #[config(default = 128)]
    pub d_model: usize,
    /// Attention heads, in the encoder and the decoder. Default 8.
    #[config(default = 8)]
    pub n_heads: usize,
    /// Encoder layers `L`. Default 3.
    #[config(default = 3)]
    pub n_layers: usize,
    /// Hidden width of the encoder's feed-forward blocks. Default 512.
    #[config(default = 512)]
    pub d_ff: usize,
    /// Hops `R` of the causal channels. Default 3.
    #[config(default = 3)]
    pub max_hops: usize,
    /// The logit clipping constant `C`. Default 10.
    #[config(default = 10.0)]
    pub tanh_clip: f64,
    /// Whether the encoder has the CGA branch. Default true.
    #[config(default = true)]
    pub use_cga: bool,
    /// Whether the decoder has PHA. Default true.
    #[config(default = true)]
    pub use_pha: bool,
    /// Rounds of per-round inference statistics the decoder's BatchNorm keeps (see
    /// [`decoder::RoundNorm`]); set by calibration by round. Default none: one set, as
    /// burn's BatchNorm keeps. An option, so that model files from before it still load.
    #[config(default = "None")]
    pub round_statistics: Option<usize>,
    /// Beyond the paper: `Some(true)` makes the decoder's BatchNorm normalize with its
    /// running statistics in training as well as at inference, neither measuring nor
    /// updating them, so that a network is trained with the normalization it is used with
    /// (see [`decoder::DecoderConfig::frozen_statistics`]). Default none, as `Some(false)`:
    /// batch statistics in training, the paper's BatchNorm. An option, so that model files
    /// from before it still load.
    #[config(default = "None")]
    pub frozen_decoder_statistics: Option<bool>,
    /// Beyond the paper: the encoder's CGA channel logits `alpha` and MixConnection logits
    /// `beta` are this factor times their stored parameters. Adam moves a parameter by at
    /// most about the learning rate per step, whatever its gradient, and these logits must
    /// move by about 1 to change what they weigh, where a weight matrix's entries are of the
    /// order of 0.1; a factor of 100 lets them move as far per step as the rest of the
    /// network relative to its size. The function is the paper's for any factor. Default
    /// none, as 1: the paper's parametrization. An option, so that model files from before
    /// it still load.
    #[config(default = "None")]
    pub logit_scale: Option<f64>,
    /// Beyond the paper: `Some(true)` adds the decoder's learned distance bias to the
    /// compatibility logits ([`decoder::DistancePrior`]). Default none, as `Some(false)`: the
    /// paper's logits. An option, so that model files from before it still load.
    #[config(default = "None")]
    pub distance_prior: Option<bool>,
    /// Beyond the paper: `Some(true)` adds to the distance prior's score a learned reward for
    /// the open tasks around each task ([`decoder::DensityPrior`]); it needs
    /// `distance_prior`. Default none, as `Some(false)`. An option, so that model files from
    /// before it still load.
    #[config(default = "None")]
    pub density_prior: Option<bool>,
    /// Beyond the paper: `Some(true)` sends a UAV home only when no task is open to it. In
    /// every pick of a round the base is closed to a UAV while some task is feasible for it
    /// and not yet taken by a teammate's earlier pick; a teacher's pick that breaks the rule
    /// is followed in imitation but not scored. A UAV home early completes nothing more,
    /// and a search teacher sends UAVs home early whenever the tasks they could reach are
    /// planned for others: a network imitating those returns learns to make them where no
    /// one else takes the tasks (docs/TRAINING.md). A rule of decoding, not a weight, so a
    /// trained model may be used either way. Default none, as `Some(false)`: the paper's
    /// masks, where the base is always open. An option, so that model files from before it
    /// still load.
    #[config(default = "None")]
    pub return_when_stuck: Option<bool>,
    /// Beyond the paper: `Some(EncoderNorm::Layer)` normalizes the encoder's residual sums
    /// with LayerNorm instead of BatchNorm, each node over its own features, so that the
    /// encoder computes the same in training and at inference and has no statistics of
    /// the training distribution to carry to other instances (docs/TRAINING.md). The
    /// decoder's BatchNorm stays. Default none, as `Some(EncoderNorm::Batch)`: the paper's
    /// BatchNorm. An option, so that model files from before it still load.
    #[config(default = "None")]
    pub encoder_norm: Option<EncoderNorm>,
    /// Beyond the paper: `Some(true)` restricts each UAV's cross-attention to the nodes open
    /// to it this round and the base ([`decoder::DecoderConfig::masked_glimpse`]), as the
    /// Attention Model masks its glimpse. Default none, as `Some(false)`: the paper's
    /// cross-attention over every node. An option, so that model files from before it
    /// still load.
    #[config(default = "None")]
    pub masked_glimpse: Option<bool>,
}

impl PolicyConfig {
    /// The paper's configuration for a variant.
    pub fn variant(variant: Variant) -> Self {
        let config = Self::new();
        match variant {
            Variant::C2tJa => config,
            Variant::AmJoint => config.with_use_cga(false).with_use_pha(false),
            Variant::NoCga => config.with_use_cga(false),
            Variant::NoPha => config.with_use_pha(false),
            Variant::NoCe => config.with_max_hops(1),
        }
    }

    /// Checks the configuration before it builds anything.
    pub fn check(&self) -> Result<(), ConfigError> {
        if self.d_model == 0 || self.n_heads == 0 || !self.d_model.is_multiple_of(self.n_heads) {
            return Err(ConfigError::Heads { d_model: self.d_model, n_heads: self.n_heads });
        }
        if self.n_layers == 0 || self.d_ff == 0 || self.max_hops == 0 {
            return Err(ConfigError::ZeroSize);
        }
        if !(self.tanh_clip.is_finite() && self.tanh_clip > 0.0) {
            return Err(ConfigError::TanhClip(self.tanh_clip));
        }
        if self.density_prior.unwrap_or(false) && !self.distance_prior.unwrap_or(false) {
            return Err(ConfigError::DensityWithoutDistance);
        }
        if let Some(scale) = self.logit_scale {
            if !(scale.is_finite() && scale > 0.0) {
                return Err(ConfigError::LogitScale(scale));
            }
        }
        Ok(())
    }

    /// Whether decoding sends a UAV home only when no task is open to it
    /// ([`PolicyConfig::return_when_stuck`]).
    pub fn returns_when_stuck(&self) -> bool {
        self.return_when_stuck.unwrap_or(false)
    }

    /// Hops of the channels the encoder consumes, or `None` without CGA.
    pub fn channel_hops(&self) -> Option<usize> {
        self.use_cga.then_some(self.max_hops)
    }

    /// Builds the network with freshly initialized weights.
    pub fn init(&self, device: &Device) -> Result<PolicyNetwork, ConfigError> {
        self.check()?;
        let layer = EncoderLayerConfig::new()
            .with_d_model(self.d_model)
            .with_n_heads(self.n_heads)
            .with_d_ff(self.d_ff)
            .with_max_hops(self.channel_hops())
            .with_logit_scale(self.logit_scale.unwrap_or(1.0))
            .with_norm(self.encoder_norm.unwrap_or_default());
        Ok(PolicyNetwork {
            encoder: EncoderConfig::new(layer).with_n_layers(self.n_layers).init(device),
            decoder: DecoderConfig::new()
                .with_d_model(self.d_model)
                .with_n_heads(self.n_heads)
                .with_tanh_clip(self.tanh_clip)
                .with_use_pha(self.use_pha)
                .with_round_statistics(self.round_statistics.unwrap_or(0))
                .with_frozen_statistics(self.frozen_decoder_statistics.unwrap_or(false))
                .with_distance_prior(self.distance_prior.unwrap_or(false))
                .with_density_prior(self.density_prior.unwrap_or(false))
                .with_masked_glimpse(self.masked_glimpse.unwrap_or(false))
                .init(device),
        })
    }
}

/// The policy network `π_θ`: the encoder and the decoder.
#[derive(Module, Debug)]
pub struct PolicyNetwork {
    pub encoder: Encoder,
    pub decoder: Decoder,
}

impl PolicyNetwork {
    /// Encodes a batch of instances once; the result serves every round of the episode.
    pub fn encode(&self, inputs: &NodeInputs) -> (EncodedNodes, Vec<LayerInspection>) {
        let (nodes, inspections) =
            self.encoder.forward(inputs.features.clone(), inputs.operators.as_ref(), Some(inputs.padding.clone()));
        let [batch, n, _] = inputs.features.dims();
        let positions = inputs.features.clone().slice([0..batch, 0..n, 0..2]);
        (self.decoder.prepare(nodes, inputs.padding.clone(), positions), inspections)
    }

    /// The logits of one round.
    pub fn round(&self, encoded: &EncodedNodes, inputs: RoundInputs) -> RoundOutputs {
        self.decoder.forward(encoded, inputs)
    }
}

/// Every gradient `grads` holds for `network`'s float parameters, as plain numbers, one
/// entry per parameter a gradient reached, in visiting order.
#[cfg(test)]
pub(crate) fn gradients(network: &PolicyNetwork, grads: &burn::optim::GradientsParams) -> Vec<Vec<f32>> {
    use burn::module::{Module, ModuleVisitor, Param};
    struct Collect<'a>(&'a burn::optim::GradientsParams, Vec<Vec<f32>>);
    impl ModuleVisitor for Collect<'_> {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            if let Some(grad) = self.0.get::<D>(param.id) {
                self.1.push(grad.into_data().try_to_vec::<f32>().unwrap());
            }
        }
    }
    let mut collect = Collect(grads, Vec::new());
    network.visit(&mut collect);
    collect.1
}
