//! The context-aware decoder (section IV.B.c): UAV state embeddings, Prospective History
//! Attention, self-attention across UAVs, cross-attention to the nodes, and the clipped
//! compatibility logits of equation (14).

use burn::module::{Param, RunningState};
use burn::nn::{BatchNorm, BatchNormConfig, Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::softmax;

use super::attention::{Attention, AttentionConfig, KeyValues, MASKED};
use super::encoder::batch_norm_features;

/// Configuration of [`ProspectiveHistoryAttention`].
#[derive(Config, Debug)]
pub struct ProspectiveHistoryAttentionConfig {
    pub d_model: usize,
}

impl ProspectiveHistoryAttentionConfig {
    pub fn init(&self, device: &Device) -> ProspectiveHistoryAttention {
        let linear = || LinearConfig::new(self.d_model, self.d_model).with_bias(false).init(device);
        ProspectiveHistoryAttention { query: linear(), key: linear(), d_model: self.d_model }
    }
}

/// Prospective History Attention, equations (9) to (11): each UAV's query is the
/// max-pool of the embeddings of the tasks it may take now (the base excluded); it
/// attends over the nodes of its own history only.
#[derive(Module, Debug)]
pub struct ProspectiveHistoryAttention {
    query: Linear,
    key: Linear,
    d_model: usize,
}

impl ProspectiveHistoryAttention {
    /// `W_context^k h_out`, computed once per encoding.
    ///
    /// # Shapes
    /// - nodes: `[batch, nodes, d_model]`
    pub fn keys(&self, nodes: Tensor<3>) -> Tensor<3> {
        self.key.forward(nodes)
    }

    /// # Shapes
    /// - nodes, keys: `[batch, nodes, d_model]`
    /// - tasks: `[batch, uavs, nodes]`, the feasibility mask `M_t` without the base
    /// - history: `[batch, uavs, nodes]`, true on the nodes of each UAV's history (the base
    ///   always)
    /// - output: the context `[batch, uavs, d_model]` and the weights `[batch, uavs, nodes]`
    pub fn forward(
        &self,
        nodes: Tensor<3>,
        keys: Tensor<3>,
        tasks: Tensor<3, Bool>,
        history: Tensor<3, Bool>,
    ) -> (Tensor<3>, Tensor<3>) {
        let pooled = masked_max_pool(nodes.clone(), tasks);
        let query = self.query.forward(pooled);
        let scores = query.matmul(keys.swap_dims(1, 2)).div_scalar((self.d_model as f32).sqrt());
        let weights = softmax(scores.mask_fill(history.bool_not(), MASKED), 2);
        (weights.clone().matmul(nodes), weights)
    }
}

/// For each UAV, the feature-wise maximum of the embeddings of its feasible tasks (the
/// mask excludes the base), or zeros when it has none.
///
/// The maximum's position is found on a detached copy and the embeddings are then
/// gathered there, so that the gradient is the max-pool's own while autodiff keeps only a
/// `[batch, uavs, d_model]` tensor instead of the `[batch, uavs, d_model, nodes]` one.
/// The search runs over the last, contiguous axis, and infeasible nodes are pushed down by
/// a broadcast penalty rather than a repeated mask: this was the decoder's hottest spot
/// (a strided arg-max over a repeated and masked copy of the embeddings).
///
/// # Shapes
/// - nodes: `[batch, nodes, d_model]`
/// - tasks: `[batch, uavs, nodes]`, feasible tasks (false at the base)
/// - output: `[batch, uavs, d_model]`
fn masked_max_pool(nodes: Tensor<3>, tasks: Tensor<3, Bool>) -> Tensor<3> {
    let [batch, n, d] = nodes.dims();
    let [_, uavs, _] = tasks.dims();
    let device = nodes.device();
    // Adding MASKED puts every infeasible node far below every feasible one, whose value
    // is left unchanged (it gets exactly zero added).
    let penalty = Tensor::<3>::zeros([batch, uavs, n], &device).mask_fill(tasks.clone().bool_not(), MASKED);
    let candidates =
        nodes.clone().detach().swap_dims(1, 2).reshape([batch, 1, d, n]).add(penalty.reshape([batch, uavs, 1, n]));
    let at = candidates.argmax(3).reshape([batch, uavs, d]);
    let gathered = nodes.gather(1, at);
    let any = tasks.any_dim(2).float();
    gathered.mul(any)
}

/// Configuration of [`Decoder`].
#[derive(Config, Debug)]
pub struct DecoderConfig {
    /// Embedding width `d_h`. Default 128.
    #[config(default = 128)]
    pub d_model: usize,
    /// Attention heads. Default 8.
    #[config(default = 8)]
    pub n_heads: usize,
    /// The clipping constant `C` of equation (14). Default 10.
    #[config(default = 10.0)]
    pub tanh_clip: f64,
    /// Whether to use Prospective History Attention (false: no history context).
    #[config(default = true)]
    pub use_pha: bool,
    /// UAV state features: x, y and remaining range. Default 3.
    #[config(default = 3)]
    pub d_uav: usize,
    /// Rounds of per-round inference statistics of the BatchNorm after the team
    /// self-attention ([`RoundNorm`]). Default 0: none, burn's running averages.
    #[config(default = 0)]
    pub round_statistics: usize,
    /// Whether the BatchNorm after the team self-attention normalizes with its running
    /// statistics in training too (beyond the paper). With batch statistics each round of
    /// a training batch is normalized by that round's own batch, which inference cannot
    /// reproduce for one instance; frozen, training and inference normalize alike, with
    /// statistics that no longer move (calibrate them first). Default false: the paper's
    /// BatchNorm.
    #[config(default = false)]
    pub frozen_statistics: bool,
    /// Whether the compatibility logits get the learned distance bias of
    /// [`DistancePrior`] (beyond the paper). Default false: the paper's logits.
    #[config(default = false)]
    pub distance_prior: bool,
    /// Whether the [`DistancePrior`] also rewards each task by the open tasks around it
    /// ([`DensityPrior`], beyond the paper). Only with the distance prior. Default false.
    #[config(default = false)]
    pub density_prior: bool,
    /// Whether each UAV's cross-attention (equation 13) attends only to the nodes open to
    /// it this round and the base (beyond the paper, as the Attention Model masks its
    /// glimpse). The paper's cross-attention attends to every node whatever the state, so
    /// the glimpse cannot tell a done or locked task from an open one; masked, it is a
    /// summary of what the UAV may do now. Default false: the paper's cross-attention.
    #[config(default = false)]
    pub masked_glimpse: bool,
}

/// How far the stored weights of a [`DistancePrior`] are scaled: Adam moves a parameter
/// by about the learning rate per step, and a weight of this prior must travel by several
/// units, where a weight matrix's entries are of the order of 0.1.
pub const DISTANCE_PRIOR_SCALE: f64 = 100.0;

/// The weights a fresh [`DistancePrior`] starts from: the leg's length and the share of
/// the remaining range, both penalized. They rank the tasks nearest first when the network's
/// own compatibilities are equal, and a trained network adds its preferences on top.
pub const DISTANCE_PRIOR_INITIAL: [f32; 2] = [8.0, 2.0];

/// The length `σ` over which a [`DensityPrior`]'s neighbours count: a task at distance `d`
/// weighs `exp(-d / σ)`, in the map's units.
pub const DENSITY_PRIOR_RADIUS: f32 = 0.1;

/// The weight a fresh [`DensityPrior`] starts from. Set by hand on a trained network without
/// the prior, it lifted greedy decoding by about half a point on Mixed T100U4 and by more on
/// clustered tasks (docs/TRAINING.md, *The density prior*).
pub const DENSITY_PRIOR_INITIAL: f32 = 2.0;

/// A learned reward on the compatibility logits for the work around each task (beyond the
/// paper): task `j` gets `w_density · ln(1 + Σ_k exp(-d(j, k) / σ))`, the sum over the other
/// tasks open to some UAV this round, with `σ` = [`DENSITY_PRIOR_RADIUS`]. It is added to the
/// [`DistancePrior`]'s score before that is made relative, so the UAV's best task still gets
/// no bias and the base none. A task among many open ones leads on to more work for the same
/// flight, which a network that embeds coordinates linearly sees poorly. The weight is
/// stored divided by [`DISTANCE_PRIOR_SCALE`].
#[derive(Module, Debug)]
pub struct DensityPrior {
    weight: Param<Tensor<1>>,
}

impl DensityPrior {
    /// A prior with the given weight.
    pub fn new(weight: f32, device: &Device) -> Self {
        let stored = weight / DISTANCE_PRIOR_SCALE as f32;
        Self { weight: Param::from_tensor(Tensor::from_data(TensorData::new(vec![stored], [1]), device)) }
    }

    /// The weight `[w_density]` as it acts on the logits.
    pub fn weight(&self) -> Tensor<1> {
        self.weight.val().mul_scalar(DISTANCE_PRIOR_SCALE)
    }

    /// Each pair of nodes' affinity `exp(-d / σ)`, zero on the diagonal: made once per
    /// encoding.
    ///
    /// # Shapes
    /// - positions: `[batch, nodes, 2]`
    /// - output: `[batch, nodes, nodes]`
    pub fn affinity(positions: Tensor<3>) -> Tensor<3> {
        let [batch, nodes, _] = positions.dims();
        let device = positions.device();
        let d = positions
            .clone()
            .reshape([batch, nodes, 1, 2])
            .sub(positions.reshape([batch, 1, nodes, 2]))
            .powi_scalar(2)
            .sum_dim(3)
            .reshape([batch, nodes, nodes])
            .sqrt();
        let diagonal = Tensor::<2, Bool>::from_data(
            TensorData::new((0..nodes * nodes).map(|i| i / nodes == i % nodes).collect::<Vec<_>>(), [nodes, nodes]),
            &device,
        )
        .reshape([1, nodes, nodes]);
        d.div_scalar(-DENSITY_PRIOR_RADIUS).exp().mask_fill(diagonal.repeat_dim(0, batch), 0.0).detach()
    }

    /// The reward of every task, the same for every UAV.
    ///
    /// # Shapes
    /// - affinity: `[batch, nodes, nodes]`, from [`DensityPrior::affinity`]
    /// - tasks: `[batch, uavs, nodes]`, the feasibility mask without the base
    /// - output: `[batch, 1, nodes]`
    pub fn reward(&self, affinity: Tensor<3>, tasks: Tensor<3, Bool>) -> Tensor<3> {
        let open = tasks.any_dim(1).float();
        let around = open.matmul(affinity).add_scalar(1.0).log().detach();
        around.mul(self.weight().reshape([1, 1, 1]))
    }
}

/// A learned bias on the compatibility logits from each UAV's distances (beyond the
/// paper): each task's penalty `-(w_leg · d(u, j) + w_range · (d(u, j) + d(j, base)) /
/// remaining(u))`, where `d(u, j)` is the leg from the UAV's position to task `j`, less the
/// penalty of the UAV's least penalized feasible task; the base gets none. The network's attention must
/// otherwise recover distances from coordinates embedded linearly, which it does poorly on
/// layouts unlike its training data; with the bias, nearness is given and the network
/// learns what to prefer beyond it. The two weights are stored divided by
/// [`DISTANCE_PRIOR_SCALE`].
#[derive(Module, Debug)]
pub struct DistancePrior {
    weights: Param<Tensor<1>>,
}

impl DistancePrior {
    /// A prior with the given weights `[w_leg, w_range]`.
    pub fn new(weights: [f32; 2], device: &Device) -> Self {
        let stored = weights.map(|w| w / DISTANCE_PRIOR_SCALE as f32);
        Self { weights: Param::from_tensor(Tensor::from_data(TensorData::new(stored.to_vec(), [2]), device)) }
    }

    /// The weights `[w_leg, w_range]` as they act on the logits.
    pub fn weights(&self) -> Tensor<1> {
        self.weights.val().mul_scalar(DISTANCE_PRIOR_SCALE)
    }

    /// The penalty of every pair, before it is made relative (see [`DistancePrior::forward`]).
    ///
    /// # Shapes
    /// - positions: `[batch, nodes, 2]`, the nodes' coordinates
    /// - to_base: `[batch, nodes]`, each node's distance to the base
    /// - uav_state: `[batch, uavs, 3]`, x, y and remaining range
    /// - output: `[batch, uavs, nodes]`
    pub fn penalty(&self, positions: Tensor<3>, to_base: Tensor<2>, uav_state: Tensor<3>) -> Tensor<3> {
        let [batch, nodes, _] = positions.dims();
        let [_, uavs, _] = uav_state.dims();
        let here = uav_state.clone().slice([0..batch, 0..uavs, 0..2]).reshape([batch, uavs, 1, 2]);
        // A remaining range of zero only occurs where nothing but the base is feasible; the
        // floor keeps the masked entries finite.
        let remaining = uav_state.slice([0..batch, 0..uavs, 2..3]).clamp_min(1e-3);
        let leg = here
            .sub(positions.reshape([batch, 1, nodes, 2]))
            .powi_scalar(2)
            .sum_dim(3)
            .reshape([batch, uavs, nodes])
            .sqrt()
            .detach();
        let share = leg.clone().add(to_base.reshape([batch, 1, nodes])).div(remaining).detach();
        let weights = self.weights();
        let w_leg = weights.clone().slice([0..1]).reshape([1, 1, 1]);
        let w_range = weights.slice([1..2]).reshape([1, 1, 1]);
        leg.mul(w_leg).add(share.mul(w_range)).neg()
    }

    /// The bias: each task's penalty relative to the least penalized task the UAV may take,
    /// so that the prior ranks the tasks by nearness and leaves the choice between the
    /// nearest task and going home to the network; the base gets none.
    ///
    /// # Shapes
    /// - positions, to_base, uav_state: as [`DistancePrior::penalty`] takes them
    /// - tasks: `[batch, uavs, nodes]`, the feasibility mask without the base
    /// - base: `[batch, uavs, nodes]`, true at the base
    /// - output: the bias `[batch, uavs, nodes]`, zero at the base and at each UAV's least
    ///   penalized feasible task
    /// - reward: `[batch, 1, nodes]`, a [`DensityPrior`]'s reward added to the score, if any
    pub fn forward(
        &self,
        positions: Tensor<3>,
        to_base: Tensor<2>,
        uav_state: Tensor<3>,
        tasks: Tensor<3, Bool>,
        base: Tensor<3, Bool>,
        reward: Option<Tensor<3>>,
    ) -> Tensor<3> {
        let penalty = self.penalty(positions, to_base, uav_state);
        let penalty = match reward {
            Some(reward) => penalty.add(reward),
            None => penalty,
        };
        // The least penalty among the feasible tasks; a UAV with none gets zero.
        let any = tasks.clone().any_dim(2);
        let best = penalty.clone().mask_fill(tasks.bool_not(), MASKED).max_dim(2).mask_fill(any.bool_not(), 0.0);
        penalty.sub(best).mask_fill(base, 0.0)
    }
}

/// Per-round inference statistics of the decoder's BatchNorm.
///
/// In training the norm after the team self-attention normalizes each round with that
/// round's batch statistics, and those move with the round: early on every UAV is out with
/// its whole range and PHA attends over the base alone, late most episodes are over. One
/// set of running statistics (even a calibrated mean over all rounds) normalizes every
/// round alike, and a network that leans on the per-round normalization then decodes
/// differently at inference than in training. These hold the mean batch statistics of each
/// round instead, measured by calibration ([`crate::model::calibrate`]); rounds beyond the
/// last measured use the last. They hold only for instances like the calibration batches
/// (docs/TRAINING.md measures how a model calibrated by round fails on larger ones). The
/// norm's own scale and shift are applied after them.
#[derive(Module, Debug)]
pub struct RoundNorm {
    /// `[rounds, d_model]`: row `r` is round `r + 1`'s mean.
    mean: RunningState<Tensor<2>>,
    /// `[rounds, d_model]`: row `r` is round `r + 1`'s variance.
    var: RunningState<Tensor<2>>,
}

impl RoundNorm {
    /// Statistics for `rounds` rounds: zero means and unit variances until calibrated.
    pub fn new(rounds: usize, d_model: usize, device: &Device) -> Self {
        Self::from_statistics(Tensor::zeros([rounds, d_model], device), Tensor::ones([rounds, d_model], device))
    }

    /// # Shapes
    /// - mean, var: `[rounds, d_model]`
    pub fn from_statistics(mean: Tensor<2>, var: Tensor<2>) -> Self {
        Self { mean: RunningState::new(mean), var: RunningState::new(var) }
    }

    /// Rounds measured.
    pub fn rounds(&self) -> usize {
        self.mean.value().dims()[0]
    }

    /// Normalizes `x` with the statistics of `round` (1-based), then scales and shifts it
    /// by `norm`'s own parameters.
    ///
    /// # Shapes
    /// - x: `[batch, uavs, d_model]`
    fn forward(&self, norm: &BatchNorm, x: Tensor<3>, round: usize) -> Tensor<3> {
        let [rounds, d] = self.mean.value().dims();
        let row = round.clamp(1, rounds) - 1;
        let mean = self.mean.value().slice([row..row + 1]).reshape([d]);
        let var = self.var.value().slice([row..row + 1]).reshape([d]);
        normalize_with(norm, x, mean, var)
    }
}

/// `norm` at inference, also on an autodiff device in training mode: its running
/// statistics, which this neither measures nor updates, then its scale and shift (whose
/// gradients flow as usual).
///
/// # Shapes
/// - x: `[batch, uavs, d_model]`
fn running_norm(norm: &BatchNorm, x: Tensor<3>) -> Tensor<3> {
    normalize_with(norm, x, norm.running_mean.value(), norm.running_var.value())
}

/// Normalizes `x` feature by feature with the given statistics, then scales and shifts it
/// by `norm`'s own parameters.
///
/// # Shapes
/// - x: `[batch, uavs, d_model]`
/// - mean, var: `[d_model]`
fn normalize_with(norm: &BatchNorm, x: Tensor<3>, mean: Tensor<1>, var: Tensor<1>) -> Tensor<3> {
    let d = x.dims()[2];
    let device = x.device();
    let mean = mean.to_device(&device).reshape([1, 1, d]);
    let var = var.to_device(&device).reshape([1, 1, d]);
    let gamma = norm.gamma.val().reshape([1, 1, d]);
    let beta = norm.beta.val().reshape([1, 1, d]);
    x.sub(mean).div(var.add_scalar(norm.epsilon).sqrt()).mul(gamma).add(beta)
}

impl DecoderConfig {
    pub fn init(&self, device: &Device) -> Decoder {
        Decoder {
            uav_embedding: LinearConfig::new(self.d_uav, self.d_model).init(device),
            pha: self.use_pha.then(|| ProspectiveHistoryAttentionConfig::new(self.d_model).init(device)),
            uav_attention: AttentionConfig::new(self.d_model, self.n_heads).init(device),
            uav_norm: BatchNormConfig::new(self.d_model).init(device),
            round_norm: (self.round_statistics > 0)
                .then(|| RoundNorm::new(self.round_statistics, self.d_model, device)),
            frozen_statistics: self.frozen_statistics,
            cross_attention: AttentionConfig::new(self.d_model, self.n_heads).init(device),
            distance_prior: self.distance_prior.then(|| DistancePrior::new(DISTANCE_PRIOR_INITIAL, device)),
            density_prior: (self.distance_prior && self.density_prior)
                .then(|| DensityPrior::new(DENSITY_PRIOR_INITIAL, device)),
            masked_glimpse: self.masked_glimpse,
            d_model: self.d_model,
            tanh_clip: self.tanh_clip,
        }
    }
}

/// The decoder.
#[derive(Module, Debug)]
pub struct Decoder {
    uav_embedding: Linear,
    pha: Option<ProspectiveHistoryAttention>,
    uav_attention: Attention,
    uav_norm: BatchNorm,
    round_norm: Option<RoundNorm>,
    /// See [`DecoderConfig::frozen_statistics`].
    frozen_statistics: bool,
    cross_attention: Attention,
    distance_prior: Option<DistancePrior>,
    density_prior: Option<DensityPrior>,
    /// See [`DecoderConfig::masked_glimpse`].
    masked_glimpse: bool,
    d_model: usize,
    tanh_clip: f64,
}

/// The node embeddings with everything the decoder derives from them once per encoding.
#[derive(Debug, Clone)]
pub struct EncodedNodes {
    /// `h_out`, `[batch, nodes, d_model]`.
    pub nodes: Tensor<3>,
    /// True for padding nodes, `[batch, nodes]`.
    pub padding: Tensor<2, Bool>,
    cross: KeyValues,
    pha_keys: Option<Tensor<3>>,
    /// The nodes' coordinates `[batch, nodes, 2]` and distances to the base `[batch,
    /// nodes]`, for the [`DistancePrior`].
    distances: Option<(Tensor<3>, Tensor<2>)>,
    /// Each pair of nodes' affinity `[batch, nodes, nodes]`, for the [`DensityPrior`].
    affinity: Option<Tensor<3>>,
    /// True at the base, `[1, 1, nodes]`: made once per encoding, so that no round
    /// uploads it.
    base: Tensor<3, Bool>,
}

impl EncodedNodes {
    /// The cross-attention's keys and values, each `[batch, heads, nodes, d_head]`.
    pub(crate) fn cross_parts(&self) -> (Tensor<4>, Tensor<4>) {
        self.cross.parts()
    }

    /// PHA's keys, `[batch, nodes, d_model]`, absent without PHA.
    pub(crate) fn pha_keys(&self) -> Option<&Tensor<3>> {
        self.pha_keys.as_ref()
    }

    /// The nodes' coordinates `[batch, nodes, 2]` and distances to the base `[batch,
    /// nodes]`, when the decoder has a distance prior.
    pub(crate) fn distances(&self) -> Option<&(Tensor<3>, Tensor<2>)> {
        self.distances.as_ref()
    }

    /// Each pair of nodes' affinity `[batch, nodes, nodes]`, when the decoder has a density
    /// prior.
    pub(crate) fn affinity(&self) -> Option<&Tensor<3>> {
        self.affinity.as_ref()
    }

    /// Each instance `times` times in a row: instance `b` becomes `b * times .. (b + 1) *
    /// times`, so that several rounds of one episode can be decoded side by side.
    pub fn repeat_each(&self, times: usize) -> Self {
        let [batch, nodes, d] = self.nodes.dims();
        let repeat =
            |x: Tensor<3>| x.reshape([batch, 1, nodes * d]).repeat_dim(1, times).reshape([batch * times, nodes, d]);
        EncodedNodes {
            nodes: repeat(self.nodes.clone()),
            padding: self
                .padding
                .clone()
                .reshape([batch, 1, nodes])
                .repeat_dim(1, times)
                .reshape([batch * times, nodes]),
            cross: self.cross.repeat_each(times),
            pha_keys: self.pha_keys.clone().map(repeat),
            base: self.base.clone(),
            distances: self.distances.clone().map(|(positions, to_base)| {
                (
                    positions.reshape([batch, 1, nodes * 2]).repeat_dim(1, times).reshape([batch * times, nodes, 2]),
                    to_base.reshape([batch, 1, nodes]).repeat_dim(1, times).reshape([batch * times, nodes]),
                )
            }),
            affinity: self.affinity.clone().map(|a| {
                a.reshape([batch, 1, nodes * nodes]).repeat_dim(1, times).reshape([batch * times, nodes, nodes])
            }),
        }
    }
}

/// The decoder's inputs for one round.
#[derive(Debug, Clone)]
pub struct RoundInputs {
    /// x, y and remaining range of every UAV, `[batch, uavs, 3]`.
    pub uav_state: Tensor<3>,
    /// The feasibility mask `M_t`, `[batch, uavs, nodes]`.
    pub feasible: Tensor<3, Bool>,
    /// Nodes in each UAV's history, the base included, `[batch, uavs, nodes]`.
    pub history: Tensor<3, Bool>,
    /// True for padding UAVs, `[batch, uavs]`.
    pub uav_padding: Tensor<2, Bool>,
    /// The round, from 1: which of the [`RoundNorm`]'s statistics apply.
    pub round: usize,
}

/// The decoder's outputs for one round.
#[derive(Debug, Clone)]
pub struct RoundOutputs {
    /// Compatibility logits `S`, `[batch, uavs, nodes]`, before masking.
    pub logits: Tensor<3>,
    /// PHA weights over each UAV's history, `[batch, uavs, nodes]` (absent without PHA).
    pub history_attention: Option<Tensor<3>>,
}

/// A linear map's weights for computing it elsewhere: the matrix `[d_input, d_output]` and
/// the bias `[d_output]`.
pub(crate) struct LinearWeights {
    pub weight: Tensor<2>,
    pub bias: Option<Tensor<1>>,
}

impl LinearWeights {
    fn of(linear: &Linear) -> Self {
        Self { weight: linear.weight.val(), bias: linear.bias.as_ref().map(|b| b.val()) }
    }
}

/// Everything one inference round of the decoder computes with, for computing it
/// elsewhere than in burn (the host rounds of [`super::decode`]).
pub(crate) struct RoundWeights {
    pub uav_embedding: LinearWeights,
    /// PHA's query projection (its keys are projected once per encoding).
    pub pha_query: Option<LinearWeights>,
    /// The team self-attention's query, key, value and output projections.
    pub team: [LinearWeights; 4],
    /// The cross-attention's query and output projections (its keys and values are
    /// projected once per encoding).
    pub cross: [LinearWeights; 2],
    pub d_model: usize,
    pub n_heads: usize,
    /// The norm's inference statistics, `[rounds, d_model]`: one row for each round when
    /// calibrated by round (later rounds use the last), else one row, the running
    /// statistics.
    pub norm_mean: Tensor<2>,
    pub norm_var: Tensor<2>,
    pub norm_gamma: Tensor<1>,
    pub norm_beta: Tensor<1>,
    pub norm_epsilon: f64,
    /// The distance prior's `[w_leg, w_range]` as they act on the logits.
    pub distance_prior: Option<Tensor<1>>,
    /// The density prior's `[w_density]` as it acts on the logits.
    pub density_prior: Option<Tensor<1>>,
    /// See [`DecoderConfig::masked_glimpse`].
    pub masked_glimpse: bool,
    pub tanh_clip: f64,
}

impl Decoder {
    /// The weights of an inference round, which normalizes with the norm's inference
    /// statistics (never a batch's).
    pub(crate) fn round_weights(&self) -> RoundWeights {
        let d = self.d_model;
        let (norm_mean, norm_var) = match &self.round_norm {
            Some(round_norm) => (round_norm.mean.value(), round_norm.var.value()),
            None => {
                (self.uav_norm.running_mean.value().reshape([1, d]), self.uav_norm.running_var.value().reshape([1, d]))
            }
        };
        let [query, key, value, output] = self.uav_attention.projections().map(LinearWeights::of);
        let [cross_query, _, _, cross_output] = self.cross_attention.projections();
        RoundWeights {
            uav_embedding: LinearWeights::of(&self.uav_embedding),
            pha_query: self.pha.as_ref().map(|pha| LinearWeights::of(&pha.query)),
            team: [query, key, value, output],
            cross: [LinearWeights::of(cross_query), LinearWeights::of(cross_output)],
            d_model: d,
            n_heads: self.cross_attention.n_heads(),
            norm_mean,
            norm_var,
            norm_gamma: self.uav_norm.gamma.val(),
            norm_beta: self.uav_norm.beta.val(),
            norm_epsilon: self.uav_norm.epsilon,
            distance_prior: self.distance_prior.as_ref().map(DistancePrior::weights),
            density_prior: self.density_prior.as_ref().map(DensityPrior::weight),
            masked_glimpse: self.masked_glimpse,
            tanh_clip: self.tanh_clip,
        }
    }

    /// The BatchNorm after the team self-attention (equation 12).
    pub(crate) fn batch_norm_mut(&mut self) -> &mut BatchNorm {
        &mut self.uav_norm
    }

    /// The per-round inference statistics, if calibrated by round.
    pub fn round_norm(&self) -> Option<&RoundNorm> {
        self.round_norm.as_ref()
    }

    /// Replaces the per-round inference statistics (`None`: the norm's running averages).
    pub(crate) fn set_round_norm(&mut self, round_norm: Option<RoundNorm>) {
        self.round_norm = round_norm;
    }

    /// Whether the norm's running statistics serve in training too.
    pub fn frozen_statistics(&self) -> bool {
        self.frozen_statistics
    }

    /// Makes the norm use its running statistics in training too, or not.
    pub(crate) fn set_frozen_statistics(&mut self, frozen: bool) {
        self.frozen_statistics = frozen;
    }

    /// The norm after the team self-attention: batch statistics in training (unless
    /// frozen), at inference the round's own statistics when calibrated by round, else the
    /// running averages.
    ///
    /// # Shapes
    /// - x: `[batch, uavs, d_model]`
    fn normalize(&self, x: Tensor<3>, round: usize) -> Tensor<3> {
        let training = x.device().is_autodiff() && self.uav_norm.training.is_enabled();
        match &self.round_norm {
            Some(round_norm) if !training || self.frozen_statistics => round_norm.forward(&self.uav_norm, x, round),
            _ if self.frozen_statistics => running_norm(&self.uav_norm, x),
            _ => batch_norm_features(&self.uav_norm, x),
        }
    }

    /// The embedding width `d_h`.
    pub fn d_model(&self) -> usize {
        self.d_model
    }

    /// Whether every round is normalized alike, whatever else the batch holds: at
    /// inference, or in training with frozen statistics, and without per-round statistics.
    /// Then the rounds of an episode whose picks are known can be scored side by side, as
    /// one batch, with the arithmetic of scoring them one after the other.
    pub fn rounds_are_independent(&self, device: &Device) -> bool {
        let training = device.is_autodiff() && self.uav_norm.training.is_enabled();
        self.round_norm.is_none() && (self.frozen_statistics || !training)
    }

    /// The distance prior, if the decoder has one.
    pub fn distance_prior(&self) -> Option<&DistancePrior> {
        self.distance_prior.as_ref()
    }

    /// Gives the decoder a distance prior with the given weights, or takes it away (and
    /// the density prior with it).
    pub fn set_distance_prior(&mut self, weights: Option<[f32; 2]>, device: &Device) {
        self.distance_prior = weights.map(|w| DistancePrior::new(w, device));
        if self.distance_prior.is_none() {
            self.density_prior = None;
        }
    }

    /// The density prior, if the decoder has one.
    pub fn density_prior(&self) -> Option<&DensityPrior> {
        self.density_prior.as_ref()
    }

    /// Gives the decoder a density prior with the given weight, or takes it away. It acts
    /// only beside a distance prior.
    pub fn set_density_prior(&mut self, weight: Option<f32>, device: &Device) {
        self.density_prior = weight.map(|w| DensityPrior::new(w, device));
    }

    /// Prepares the per-encoding projections.
    ///
    /// # Shapes
    /// - nodes: `[batch, nodes, d_model]`
    /// - padding: `[batch, nodes]`
    /// - positions: `[batch, nodes, 2]`, the nodes' coordinates, the base first
    pub fn prepare(&self, nodes: Tensor<3>, padding: Tensor<2, Bool>, positions: Tensor<3>) -> EncodedNodes {
        let distances = self.distance_prior.as_ref().map(|_| {
            let [batch, n, _] = positions.dims();
            let base = positions.clone().slice([0..batch, 0..1, 0..2]);
            let to_base = positions.clone().sub(base).powi_scalar(2).sum_dim(2).reshape([batch, n]).sqrt();
            (positions.clone().detach(), to_base.detach())
        });
        let affinity = self.density_prior.as_ref().map(|_| DensityPrior::affinity(positions.clone()));
        let n = nodes.dims()[1];
        let base = Tensor::<1, Bool>::from_data(
            TensorData::new((0..n).map(|j| j == 0).collect::<Vec<_>>(), [n]),
            &nodes.device(),
        )
        .reshape([1, 1, n]);
        EncodedNodes {
            cross: self.cross_attention.keys_values(nodes.clone()),
            pha_keys: self.pha.as_ref().map(|pha| pha.keys(nodes.clone())),
            distances,
            affinity,
            base,
            nodes,
            padding,
        }
    }

    /// One round of equations (9) to (14).
    pub fn forward(&self, encoded: &EncodedNodes, inputs: RoundInputs) -> RoundOutputs {
        let [batch, uavs, _] = inputs.feasible.dims();
        let base = encoded.base.clone().repeat_dim(0, batch).repeat_dim(1, uavs);
        let tasks = inputs.feasible.clone().bool_and(base.clone().bool_not());
        // The cross-attention's mask: the padding nodes, and with a masked glimpse every
        // node but the base that is not open to the UAV (a UAV always sees the base, so no
        // row is empty).
        let glimpse_masked = if self.masked_glimpse {
            inputs.feasible.clone().bool_or(base.clone()).bool_not()
        } else {
            let [_, n] = encoded.padding.dims();
            encoded.padding.clone().reshape([batch, 1, n])
        };
        let reward = match (&self.density_prior, &encoded.affinity) {
            (Some(prior), Some(affinity)) => Some(prior.reward(affinity.clone(), tasks.clone())),
            _ => None,
        };
        let bias = match (&self.distance_prior, &encoded.distances) {
            (Some(prior), Some((positions, to_base))) => Some(prior.forward(
                positions.clone(),
                to_base.clone(),
                inputs.uav_state.clone(),
                tasks.clone(),
                base,
                reward,
            )),
            _ => None,
        };
        let uavs = self.uav_embedding.forward(inputs.uav_state);
        let (uavs, history_attention) = match (&self.pha, &encoded.pha_keys) {
            (Some(pha), Some(keys)) => {
                let (context, weights) = pha.forward(encoded.nodes.clone(), keys.clone(), tasks, inputs.history);
                (uavs.add(context), Some(weights))
            }
            _ => (uavs, None),
        };
        let team = self.uav_attention.forward(uavs.clone(), uavs.clone(), Some(inputs.uav_padding)).context;
        let uavs = self.normalize(team.add(uavs), inputs.round);
        let uavs = self.cross_attention.attend(uavs, &encoded.cross, Some(glimpse_masked)).context;
        let scores = uavs.matmul(encoded.nodes.clone().swap_dims(1, 2)).div_scalar((self.d_model as f32).sqrt());
        let logits = scores.tanh().mul_scalar(self.tanh_clip);
        let logits = match bias {
            Some(bias) => logits.add(bias),
            None => logits,
        };
        RoundOutputs { logits, history_attention }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The penalty is `-(w_leg · leg + w_range · (leg + way home) / remaining)`, entry by
    /// entry, with the weights it was given; the bias is each task's penalty less that of
    /// the UAV's least penalized feasible task, and zero at the base.
    #[test]
    fn the_distance_prior_penalizes_the_leg_and_the_share_of_the_range() {
        let device = Device::flex();
        let positions = [[0.5, 0.5], [0.5, 0.9], [0.2, 0.1]];
        let uavs = [[0.5, 0.5, 2.0], [0.2, 0.5, 0.8]];
        let prior = DistancePrior::new([3.0, 1.5], &device);
        let flat: Vec<f32> = positions.iter().flatten().copied().collect();
        let to_base: Vec<f32> =
            positions.iter().map(|p| ((p[0] - 0.5f32).powi(2) + (p[1] - 0.5f32).powi(2)).sqrt()).collect();
        let state: Vec<f32> = uavs.iter().flatten().copied().collect();
        let inputs = || {
            (
                Tensor::<3>::from_data(TensorData::new(flat.clone(), [1, 3, 2]), &device),
                Tensor::<2>::from_data(TensorData::new(to_base.clone(), [1, 3]), &device),
                Tensor::<3>::from_data(TensorData::new(state.clone(), [1, 2, 3]), &device),
            )
        };
        let (p, b, s) = inputs();
        let penalty = prior.penalty(p, b, s).into_data().try_to_vec::<f32>().unwrap();
        // UAV 0 may take both tasks, UAV 1 only task 2.
        let feasible = [true, true, true, true, false, true];
        let (p, b, s) = inputs();
        let tasks: Vec<bool> = feasible.iter().enumerate().map(|(k, &f)| f && k % 3 != 0).collect();
        let tasks = Tensor::<3, Bool>::from_data(TensorData::new(tasks, [1, 2, 3]), &device);
        let base: Vec<bool> = (0..6).map(|k| k % 3 == 0).collect();
        let base = Tensor::<3, Bool>::from_data(TensorData::new(base, [1, 2, 3]), &device);
        let bias = prior.forward(p, b, s, tasks, base, None).into_data().try_to_vec::<f32>().unwrap();
        for u in 0..2 {
            let best = (1..3).filter(|&j| feasible[u * 3 + j]).map(|j| penalty[u * 3 + j]).fold(f32::MIN, f32::max);
            assert_eq!(bias[u * 3], 0.0, "the base gets no bias");
            for j in 1..3 {
                let expected = penalty[u * 3 + j] - best;
                assert!(
                    (bias[u * 3 + j] - expected).abs() < 1e-5,
                    "UAV {u}, task {j}: {} against {expected}",
                    bias[u * 3 + j]
                );
            }
        }
        assert!(bias.iter().all(|&x| x <= 1e-6), "the least penalized feasible task gets zero, the others less");
        let bias = penalty;
        for (u, uav) in uavs.iter().enumerate() {
            for (j, p) in positions.iter().enumerate() {
                let leg = ((uav[0] - p[0]).powi(2) + (uav[1] - p[1]).powi(2)).sqrt();
                let expected = -(3.0 * leg + 1.5 * (leg + to_base[j]) / uav[2]);
                let got = bias[u * 3 + j];
                assert!((got - expected).abs() < 1e-5, "UAV {u}, node {j}: {got} against {expected}");
            }
        }
    }

    /// Each task's reward is `w · ln(1 + Σ exp(-d / σ))` over the other tasks open to some
    /// UAV, the same for every UAV: a task closed to all counts for none, and a task's own
    /// openness does not count for it.
    #[test]
    fn the_density_prior_rewards_the_open_tasks_around_each_task() {
        let device = Device::flex();
        let positions = [[0.5f32, 0.5], [0.5, 0.6], [0.6, 0.6], [0.9, 0.1], [0.55, 0.55]];
        let flat: Vec<f32> = positions.iter().flatten().copied().collect();
        let positions_t = Tensor::<3>::from_data(TensorData::new(flat, [1, 5, 2]), &device);
        let affinity = DensityPrior::affinity(positions_t);
        // Task 1 is open to UAV 0, tasks 2 and 3 to UAV 1, task 4 to neither.
        let tasks = [false, true, false, false, false, false, false, true, true, false];
        let tasks = Tensor::<3, Bool>::from_data(TensorData::new(tasks.to_vec(), [1, 2, 5]), &device);
        let prior = DensityPrior::new(1.5, &device);
        let reward = prior.reward(affinity, tasks).into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(reward.len(), 5, "one reward per node, shared by the UAVs");
        let open = [1, 2, 3];
        for (j, p) in positions.iter().enumerate() {
            let around: f32 = open
                .iter()
                .filter(|&&k| k != j)
                .map(|&k: &usize| {
                    let q = positions[k];
                    (-((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt() / DENSITY_PRIOR_RADIUS).exp()
                })
                .sum();
            let expected = 1.5 * (1.0 + around).ln();
            assert!((reward[j] - expected).abs() < 1e-5, "node {j}: {} against {expected}", reward[j]);
        }
        assert!(reward[4] > reward[3], "a task among open ones gets more than a lone one");
    }

    /// The density prior is refused without the distance prior, whose score it adds to.
    #[test]
    fn the_density_prior_needs_the_distance_prior() {
        let config = crate::model::PolicyConfig::new().with_density_prior(Some(true));
        assert!(matches!(config.check(), Err(crate::model::ConfigError::DensityWithoutDistance)));
        assert!(config.with_distance_prior(Some(true)).check().is_ok());
    }

    /// Under a masked glimpse a node closed to every UAV and in no history changes no open
    /// pair's logit, whatever its embedding; under the paper's cross-attention it does.
    #[test]
    fn a_masked_glimpse_ignores_the_nodes_closed_to_the_uav() {
        let device = Device::flex();
        let (n, d) = (5, 8);
        let embeddings = |closed: f32| -> Tensor<3> {
            let values: Vec<f32> = (0..n * d)
                .map(|i| if i / d == 3 { closed * ((i % d) as f32 - 3.5) } else { ((i * 13 % 11) as f32 - 5.0) / 4.0 })
                .collect();
            Tensor::from_data(TensorData::new(values, [1, n, d]), &device)
        };
        let positions: Vec<f32> = (0..n * 2).map(|i| ((i * 7 % 10) as f32) / 10.0).collect();
        let positions = Tensor::<3>::from_data(TensorData::new(positions, [1, n, 2]), &device);
        let padding = Tensor::<2, Bool>::from_data(TensorData::new(vec![false; n], [1, n]), &device);
        // Node 3 is closed to both UAVs; node 4 is open to UAV 1 only.
        let feasible = [true, true, true, false, false, true, false, true, false, true];
        let history: Vec<bool> = (0..2 * n).map(|k| k % n == 0 || k == 2).collect();
        let inputs = || RoundInputs {
            uav_state: Tensor::from_data(TensorData::new(vec![0.5, 0.5, 1.5, 0.3, 0.6, 1.2], [1, 2, 3]), &device),
            feasible: Tensor::from_data(TensorData::new(feasible.to_vec(), [1, 2, n]), &device),
            history: Tensor::from_data(TensorData::new(history.clone(), [1, 2, n]), &device),
            uav_padding: Tensor::from_data(TensorData::new(vec![false; 2], [1, 2]), &device),
            round: 1,
        };
        for masked in [true, false] {
            let decoder = DecoderConfig::new()
                .with_d_model(d)
                .with_n_heads(2)
                .with_distance_prior(true)
                .with_masked_glimpse(masked)
                .init(&device);
            let logits = |closed: f32| -> Vec<f32> {
                let encoded = decoder.prepare(embeddings(closed), padding.clone(), positions.clone());
                decoder.forward(&encoded, inputs()).logits.into_data().try_to_vec::<f32>().unwrap()
            };
            let (a, b) = (logits(1.0), logits(-3.0));
            let open: Vec<usize> = (0..2 * n).filter(|&k| feasible[k]).collect();
            let moved = open.iter().any(|&k| (a[k] - b[k]).abs() > 1e-5);
            assert_eq!(moved, !masked, "masked glimpse {masked}: the closed node moved an open pair's logit: {moved}");
        }
    }

    /// The pooled embedding of each UAV is, feature by feature, the maximum over its
    /// feasible tasks (never the base), or zero when it has none.
    #[test]
    fn masked_max_pool_is_the_featurewise_maximum_over_feasible_tasks() {
        let device = Device::flex();
        let (batch, uavs, n, d) = (2, 3, 7, 5);
        let values: Vec<f32> = (0..batch * n * d).map(|i| ((i * 37 % 23) as f32 - 11.0) * 0.7).collect();
        let feasible: Vec<bool> = (0..batch * uavs * n).map(|i| (i * 5 % 7) < 3).collect();
        // The last UAV of the first instance may take only the base: it pools to zeros.
        let mut feasible = feasible;
        for j in 0..n {
            feasible[(uavs - 1) * n + j] = j == 0;
        }
        let nodes = Tensor::<3>::from_data(TensorData::new(values.clone(), [batch, n, d]), &device);
        let tasks: Vec<bool> = feasible.iter().enumerate().map(|(k, &f)| f && k % n != 0).collect();
        let mask = Tensor::<3, Bool>::from_data(TensorData::new(tasks, [batch, uavs, n]), &device);
        let pooled: Vec<f32> = masked_max_pool(nodes, mask).into_data().try_to_vec::<f32>().unwrap();
        for b in 0..batch {
            for u in 0..uavs {
                for k in 0..d {
                    let expected = (1..n)
                        .filter(|&j| feasible[(b * uavs + u) * n + j])
                        .map(|j| values[(b * n + j) * d + k])
                        .fold(None, |best: Option<f32>, v| Some(best.map_or(v, |m| m.max(v))))
                        .unwrap_or(0.0);
                    assert_eq!(pooled[(b * uavs + u) * d + k], expected, "instance {b}, UAV {u}, feature {k}");
                }
            }
        }
    }
}
