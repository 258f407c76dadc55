//! The decoder's inference round computed on the host, for decoding the plans alone.
//!
//! With one instance in a batch, a round of the decoder is a few dozen tensor operations
//! on tensors of a few UAVs by a few hundred nodes, and on the CPU backend (more so in
//! wasm) their dispatch and their scalar softmax cost more than their arithmetic. Decoding
//! for the plans alone (unscored, uninspected, on a device without autodiff) therefore
//! reads the decoder's weights and each encoding's tensors back once, and computes every
//! round's logits here in plain `f32`: the arithmetic of
//! [`Decoder::forward`](crate::model::decoder::Decoder::forward) at inference, step by
//! step, with only the sums taken in another order and `exp` by another formula, so the
//! logits agree to rounding (a test checks they do, and that the picks are the same but
//! where two pairs tie to rounding). The rounds then read nothing back, on WebGPU too.
//!
//! The loops run along contiguous rows (an encoding's keys and embeddings are transposed
//! once when read) and are those of [`crate::model::kernels`], in the widest vectors the
//! CPU has; with `tanh` from `libm` they give the same numbers natively and in wasm.

use super::read::Reads;
use super::DecodeError;
use crate::model::decoder::{EncodedNodes, LinearWeights, RoundWeights};
use crate::model::features::RoundData;
use crate::model::kernels::{axpy, dot, softmax, wide};

/// A linear map on the host: `weight` is `[input, output]`, as burn keeps it.
struct Linear {
    weight: Vec<f32>,
    bias: Option<Vec<f32>>,
    output: usize,
}

impl Linear {
    /// `y = x W + b`, `y` as long as the map has outputs.
    #[inline(always)]
    fn apply(&self, x: &[f32], y: &mut [f32]) {
        y.fill(0.0);
        for (&xi, row) in x.iter().zip(self.weight.chunks_exact(self.output)) {
            axpy(y, xi, row);
        }
        if let Some(bias) = &self.bias {
            for (out, b) in y.iter_mut().zip(bias) {
                *out += b;
            }
        }
    }

    /// [`Linear::apply`] to rows `rows` of `x` (`[rows, input]`), into a new `[rows, output]`
    /// (zero in the other rows).
    #[inline(always)]
    fn apply_rows(&self, x: &[f32], rows: &[usize], count: usize) -> Vec<f32> {
        let input = self.weight.len() / self.output;
        let mut y = vec![0.0f32; count * self.output];
        for &r in rows {
            self.apply(&x[r * input..(r + 1) * input], &mut y[r * self.output..(r + 1) * self.output]);
        }
        y
    }
}

/// The decoder's inference weights on the host.
pub(super) struct HostDecoder {
    d_model: usize,
    n_heads: usize,
    uav_embedding: Linear,
    pha_query: Option<Linear>,
    /// Query, key, value and output of the team self-attention.
    team: [Linear; 4],
    /// Query and output of the cross-attention.
    cross: [Linear; 2],
    /// `[rounds, d_model]` inference statistics, row `r` for round `r + 1`, the last row
    /// for every later round.
    norm_mean: Vec<f32>,
    norm_var: Vec<f32>,
    norm_gamma: Vec<f32>,
    norm_beta: Vec<f32>,
    norm_epsilon: f32,
    distance_prior: Option<[f32; 2]>,
    density_prior: Option<f32>,
    masked_glimpse: bool,
    tanh_clip: f32,
}

/// An encoding's tensors on the host, flattened.
pub(super) struct HostEncoding {
    nodes: usize,
    /// `h_out`, `[batch, nodes, d_model]`.
    embeddings: Vec<f32>,
    /// `h_out` transposed, `[batch, d_model, nodes]`.
    embeddings_t: Vec<f32>,
    /// The cross-attention's keys, transposed, `[batch, heads, d_head, nodes]`.
    keys_t: Vec<f32>,
    /// The cross-attention's values, `[batch, heads, nodes, d_head]`.
    values: Vec<f32>,
    /// PHA's keys, `[batch, nodes, d_model]`.
    pha_keys: Option<Vec<f32>>,
    /// True for padding nodes, `[batch, nodes]`.
    padding: Vec<bool>,
    /// Coordinates `[batch, nodes, 2]` and distances to the base `[batch, nodes]`.
    distances: Option<(Vec<f32>, Vec<f32>)>,
    /// Each pair of nodes' affinity, `[batch, nodes, nodes]`, for the density prior.
    affinity: Option<Vec<f32>>,
}

/// `[outer, rows, columns]` flattened, as `[outer, columns, rows]`.
fn transpose(x: &[f32], rows: usize, columns: usize) -> Vec<f32> {
    let mut out = vec![0.0f32; x.len()];
    for (block, out) in x.chunks_exact(rows * columns).zip(out.chunks_exact_mut(rows * columns)) {
        for r in 0..rows {
            for c in 0..columns {
                out[c * rows + r] = block[r * columns + c];
            }
        }
    }
    out
}

/// Where a linear map's tensors come back in a [`Reads`].
struct LinearAt {
    weight: usize,
    bias: Option<usize>,
    output: usize,
}

fn push_linear(reads: &mut Reads, linear: LinearWeights) -> LinearAt {
    let output = linear.weight.dims()[1];
    LinearAt { weight: reads.push(linear.weight), bias: linear.bias.map(|b| reads.push(b)), output }
}

fn take_linear(values: &mut [Vec<f32>], at: &LinearAt) -> Linear {
    Linear {
        weight: std::mem::take(&mut values[at.weight]),
        bias: at.bias.map(|b| std::mem::take(&mut values[b])),
        output: at.output,
    }
}

/// Where an encoding's tensors come back in a [`Reads`], and its shape.
struct EncodingAt {
    shape: [usize; 4],
    embeddings: usize,
    keys: usize,
    values: usize,
    pha_keys: Option<usize>,
    padding: usize,
    distances: Option<(usize, usize)>,
    affinity: Option<usize>,
}

fn push_encoding(reads: &mut Reads, encoded: &EncodedNodes) -> EncodingAt {
    let (keys, values) = encoded.cross_parts();
    let [batch, heads, nodes, d_head] = keys.dims();
    EncodingAt {
        shape: [batch, heads, nodes, d_head],
        embeddings: reads.push(encoded.nodes.clone()),
        keys: reads.push(keys),
        values: reads.push(values),
        pha_keys: encoded.pha_keys().map(|k| reads.push(k.clone())),
        padding: reads.push(encoded.padding.clone().float()),
        distances: encoded.distances().map(|(p, b)| (reads.push(p.clone()), reads.push(b.clone()))),
        affinity: encoded.affinity().map(|a| reads.push(a.clone())),
    }
}

fn take_encoding(values: &mut [Vec<f32>], at: &EncodingAt) -> HostEncoding {
    let [_, heads, nodes, d_head] = at.shape;
    let mut take = |i: usize| std::mem::take(&mut values[i]);
    let embeddings = take(at.embeddings);
    HostEncoding {
        nodes,
        embeddings_t: transpose(&embeddings, nodes, heads * d_head),
        embeddings,
        keys_t: transpose(&take(at.keys), nodes, d_head),
        values: take(at.values),
        pha_keys: at.pha_keys.map(&mut take),
        padding: take(at.padding).into_iter().map(|p| p != 0.0).collect(),
        distances: at.distances.map(|(p, b)| (take(p), take(b))),
        affinity: at.affinity.map(&mut take),
    }
}

impl HostEncoding {
    /// Reads an encoding back (one read).
    pub(super) async fn read(encoded: &EncodedNodes) -> Result<Self, DecodeError> {
        let mut reads = Reads::default();
        let at = push_encoding(&mut reads, encoded);
        Ok(take_encoding(&mut reads.read().await?, &at))
    }
}

impl HostDecoder {
    /// Reads the decoder's inference weights and an encoding back, in one read.
    pub(super) async fn read(
        weights: RoundWeights,
        encoded: &EncodedNodes,
    ) -> Result<(Self, HostEncoding), DecodeError> {
        let mut reads = Reads::default();
        let uav_embedding = push_linear(&mut reads, weights.uav_embedding);
        let pha_query = weights.pha_query.map(|l| push_linear(&mut reads, l));
        let team = weights.team.map(|l| push_linear(&mut reads, l));
        let cross = weights.cross.map(|l| push_linear(&mut reads, l));
        let norm = [weights.norm_mean, weights.norm_var].map(|t| reads.push(t));
        let affine = [weights.norm_gamma, weights.norm_beta].map(|t| reads.push(t));
        let prior = weights.distance_prior.map(|t| reads.push(t));
        let density = weights.density_prior.map(|t| reads.push(t));
        let encoding = push_encoding(&mut reads, encoded);
        let mut values = reads.read().await?;
        let decoder = HostDecoder {
            d_model: weights.d_model,
            n_heads: weights.n_heads,
            uav_embedding: take_linear(&mut values, &uav_embedding),
            pha_query: pha_query.map(|at| take_linear(&mut values, &at)),
            team: team.map(|at| take_linear(&mut values, &at)),
            cross: cross.map(|at| take_linear(&mut values, &at)),
            norm_mean: std::mem::take(&mut values[norm[0]]),
            norm_var: std::mem::take(&mut values[norm[1]]),
            norm_gamma: std::mem::take(&mut values[affine[0]]),
            norm_beta: std::mem::take(&mut values[affine[1]]),
            norm_epsilon: weights.norm_epsilon as f32,
            distance_prior: prior.map(|at| [values[at][0], values[at][1]]),
            density_prior: density.map(|at| values[at][0]),
            masked_glimpse: weights.masked_glimpse,
            tanh_clip: weights.tanh_clip as f32,
        };
        Ok((decoder, take_encoding(&mut values, &encoding)))
    }

    /// The round's compatibility logits, `[batch, uavs, nodes]` flattened, as
    /// [`Decoder::forward`](crate::model::decoder::Decoder::forward) computes them at
    /// inference, at every feasible pair; elsewhere they are zero (the pickers mask them).
    /// A batch element with no feasible pair (an episode that is over) is skipped.
    pub(super) fn logits(
        &self,
        encoding: &HostEncoding,
        data: &RoundData,
        round: usize,
        [batch, uavs, nodes]: [usize; 3],
    ) -> Vec<f32> {
        debug_assert_eq!(encoding.nodes, nodes);
        let mut logits = vec![0.0f32; batch * uavs * nodes];
        for (b, out) in logits.chunks_exact_mut(uavs * nodes).enumerate() {
            let feasible = &data.feasible[b * uavs * nodes..(b + 1) * uavs * nodes];
            if feasible.contains(&true) {
                let element = Element { encoding, data, b, uavs, nodes, d: self.d_model };
                element_logits(self, &element, round, out);
            }
        }
        logits
    }

    /// One batch element's logits, `[uavs, nodes]` flattened into `out`. Inlined, with
    /// everything it calls, into [`element_logits`].
    #[inline(always)]
    fn element(&self, e: &Element<'_>, round: usize, out: &mut [f32]) {
        let (d, uavs, nodes) = (e.d, e.uavs, e.nodes);
        let live: Vec<usize> = (0..uavs).filter(|&u| !e.data.uav_padding[e.b * uavs + u]).collect();
        let states = &e.data.uav_state[e.b * uavs * 3..(e.b + 1) * uavs * 3];

        // The UAV embeddings, with PHA's context added to each.
        let mut team_in = self.uav_embedding.apply_rows(states, &live, uavs);
        if let (Some(query), Some(keys)) = (&self.pha_query, &e.encoding.pha_keys) {
            for &u in &live {
                let context = self.history_context(e, query, keys, u);
                for (x, c) in team_in[u * d..(u + 1) * d].iter_mut().zip(&context) {
                    *x += c;
                }
            }
        }

        // The team self-attention among the UAVs that exist, the residual, then the norm.
        // Three calls rather than an array's `map`, whose closure would not be inlined.
        let q = self.team[0].apply_rows(&team_in, &live, uavs);
        let k = self.team[1].apply_rows(&team_in, &live, uavs);
        let v = self.team[2].apply_rows(&team_in, &live, uavs);
        let heads = self.n_heads;
        let d_head = d / heads;
        let head_scale = (d_head as f32).sqrt();
        let mut context = vec![0.0f32; uavs * d];
        let head = |u: usize, h: usize| (u * d + h * d_head)..(u * d + (h + 1) * d_head);
        for &u in &live {
            for h in 0..heads {
                let mut weights: Vec<f32> =
                    live.iter().map(|&w| dot(&q[head(u, h)], &k[head(w, h)]) / head_scale).collect();
                softmax(&mut weights);
                let out = &mut context[head(u, h)];
                for (&weight, &w) in weights.iter().zip(&live) {
                    axpy(out, weight, &v[head(w, h)]);
                }
            }
        }
        let team = self.team[3].apply_rows(&context, &live, uavs);
        let rows = self.norm_mean.len() / d;
        let row = round.clamp(1, rows) - 1;
        let (mean, var) = (&self.norm_mean[row * d..(row + 1) * d], &self.norm_var[row * d..(row + 1) * d]);
        let mut normed = vec![0.0f32; uavs * d];
        for &u in &live {
            for f in 0..d {
                let x = team[u * d + f] + team_in[u * d + f];
                normed[u * d + f] =
                    (x - mean[f]) / (var[f] + self.norm_epsilon).sqrt() * self.norm_gamma[f] + self.norm_beta[f];
            }
        }

        // The cross-attention to the nodes that are not padding (with a masked glimpse, to
        // the base and the nodes open to the UAV), then the clipped logits.
        let cross_q = self.cross[0].apply_rows(&normed, &live, uavs);
        let padding = &e.encoding.padding[e.b * nodes..(e.b + 1) * nodes];
        let mut attended = vec![0.0f32; uavs * d];
        let mut weights = vec![0.0f32; nodes];
        let mut hidden = padding.to_vec();
        for &u in &live {
            if self.masked_glimpse {
                let open_to = e.feasible(u);
                for (j, hide) in hidden.iter_mut().enumerate() {
                    *hide = j != 0 && !open_to[j];
                }
            }
            for h in 0..heads {
                let query = &cross_q[head(u, h)];
                let at = (e.b * heads + h) * d_head * nodes;
                weights.fill(0.0);
                for (c, &qc) in query.iter().enumerate() {
                    axpy(&mut weights, qc, &e.encoding.keys_t[at + c * nodes..at + (c + 1) * nodes]);
                }
                for (w, &hide) in weights.iter_mut().zip(&hidden) {
                    *w = if hide { f32::NEG_INFINITY } else { *w / head_scale };
                }
                softmax(&mut weights);
                let out = &mut attended[head(u, h)];
                let values = &e.encoding.values[at..at + nodes * d_head];
                for (&weight, row) in weights.iter().zip(values.chunks_exact(d_head)) {
                    axpy(out, weight, row);
                }
            }
        }
        let glimpse = self.cross[1].apply_rows(&attended, &live, uavs);
        let scale = (d as f32).sqrt();
        let transposed = &e.encoding.embeddings_t[e.b * d * nodes..(e.b + 1) * d * nodes];
        let mut scores = vec![0.0f32; nodes];
        let reward = self.density_reward(e);
        for &u in &live {
            scores.fill(0.0);
            for (g, column) in glimpse[u * d..(u + 1) * d].iter().zip(transposed.chunks_exact(nodes)) {
                axpy(&mut scores, *g, column);
            }
            let open_to = e.feasible(u);
            let bias = self.prior_bias(e, u, reward.as_deref());
            let row = &mut out[u * nodes..(u + 1) * nodes];
            for j in (0..nodes).filter(|&j| open_to[j]) {
                let logit = libm::tanhf(scores[j] / scale) * self.tanh_clip;
                row[j] = match &bias {
                    Some(bias) => logit + bias[j],
                    None => logit,
                };
            }
        }
    }

    /// PHA's context for UAV `u`: its query is the feature-wise maximum of the embeddings
    /// of its feasible tasks (the base excluded; zeros when there are none), and it attends
    /// over the nodes of its history.
    #[inline(always)]
    fn history_context(&self, e: &Element<'_>, query: &Linear, keys: &[f32], u: usize) -> Vec<f32> {
        let (d, nodes) = (e.d, e.nodes);
        let open_to = e.feasible(u);
        let mut pooled = vec![f32::NEG_INFINITY; d];
        let mut any = false;
        for j in (1..nodes).filter(|&j| open_to[j]) {
            any = true;
            for (p, &x) in pooled.iter_mut().zip(e.embedding(j)) {
                *p = p.max(x);
            }
        }
        if !any {
            pooled.fill(0.0);
        }
        let mut q = vec![0.0f32; d];
        query.apply(&pooled, &mut q);
        let history = &e.data.history[(e.b * e.uavs + u) * nodes..(e.b * e.uavs + u + 1) * nodes];
        let visited: Vec<usize> = (0..nodes).filter(|&j| history[j]).collect();
        let scale = (d as f32).sqrt();
        let at = |j: usize| (e.b * nodes + j) * d..(e.b * nodes + j + 1) * d;
        let mut weights: Vec<f32> = visited.iter().map(|&j| dot(&q, &keys[at(j)]) / scale).collect();
        softmax(&mut weights);
        let mut context = vec![0.0f32; d];
        for (&weight, &j) in weights.iter().zip(&visited) {
            axpy(&mut context, weight, e.embedding(j));
        }
        context
    }

    /// The density prior's reward of every node, `[nodes]` (see
    /// [`DensityPrior`](crate::model::decoder::DensityPrior)): `w · ln(1 + Σ_k a(j, k))`
    /// over the tasks `k` open to some UAV this round, `a` the encoding's affinity.
    #[inline(always)]
    fn density_reward(&self, e: &Element<'_>) -> Option<Vec<f32>> {
        let (w, affinity) = (self.density_prior?, e.encoding.affinity.as_ref()?);
        let (uavs, nodes) = (e.uavs, e.nodes);
        let open: Vec<usize> = (1..nodes).filter(|&k| (0..uavs).any(|v| e.feasible(v)[k])).collect();
        let block = &affinity[e.b * nodes * nodes..(e.b + 1) * nodes * nodes];
        let mut around = vec![0.0f32; nodes];
        for &k in &open {
            axpy(&mut around, 1.0, &block[k * nodes..(k + 1) * nodes]);
        }
        Some(around.into_iter().map(|a| w * libm::logf(1.0 + a)).collect())
    }

    /// The distance prior's bias for UAV `u`, `[nodes]`, where it may go (see
    /// [`DistancePrior`](crate::model::decoder::DistancePrior)): each task's penalty, with
    /// the density prior's `reward` added where there is one, less that of the UAV's least
    /// penalized feasible task, zero at the base.
    #[inline(always)]
    fn prior_bias(&self, e: &Element<'_>, u: usize, reward: Option<&[f32]>) -> Option<Vec<f32>> {
        let ([w_leg, w_range], (positions, to_base)) = (self.distance_prior?, e.encoding.distances.as_ref()?);
        let (b, nodes) = (e.b, e.nodes);
        let state = &e.data.uav_state[(b * e.uavs + u) * 3..(b * e.uavs + u + 1) * 3];
        let open_to = e.feasible(u);
        let remaining = state[2].max(1e-3);
        let mut penalty = vec![0.0f32; nodes];
        let mut best = f32::NEG_INFINITY;
        for j in (1..nodes).filter(|&j| open_to[j]) {
            let (dx, dy) = (state[0] - positions[(b * nodes + j) * 2], state[1] - positions[(b * nodes + j) * 2 + 1]);
            let leg = (dx * dx + dy * dy).sqrt();
            let share = (leg + to_base[b * nodes + j]) / remaining;
            penalty[j] = -(leg * w_leg + share * w_range);
            if let Some(reward) = reward {
                penalty[j] += reward[j];
            }
            best = best.max(penalty[j]);
        }
        if best == f32::NEG_INFINITY {
            best = 0.0;
        }
        for p in penalty.iter_mut().skip(1) {
            *p -= best;
        }
        penalty[0] = 0.0;
        Some(penalty)
    }
}

wide! {
    /// [`HostDecoder::element`] in wide vectors.
    fn element_logits(decoder: &HostDecoder, e: &Element<'_>, round: usize, out: &mut [f32]) {
        decoder.element(e, round, out)
    }
}

/// One batch element of a round: its encoding, the round's inputs, and the shapes.
struct Element<'a> {
    encoding: &'a HostEncoding,
    data: &'a RoundData,
    b: usize,
    uavs: usize,
    nodes: usize,
    d: usize,
}

impl Element<'_> {
    /// Node `j`'s embedding, `[d_model]`.
    #[inline(always)]
    fn embedding(&self, j: usize) -> &[f32] {
        let at = (self.b * self.nodes + j) * self.d;
        &self.encoding.embeddings[at..at + self.d]
    }

    /// Where UAV `u` may go, `[nodes]`.
    #[inline(always)]
    fn feasible(&self, u: usize) -> &[bool] {
        let at = (self.b * self.uavs + u) * self.nodes;
        &self.data.feasible[at..at + self.nodes]
    }
}

#[cfg(test)]
mod tests {
    use burn::module::{Module, ModuleMapper, Param, RunningState};
    use burn::prelude::*;

    use super::super::{allocate_on_host, apply_round, block_on, encode_episodes, Selection};
    use super::*;
    use crate::generator::{generate, GeneratorConfig, Structure};
    use crate::instance::Instance;
    use crate::mdp::{Env, EnvOptions};
    use crate::model::decoder::RoundNorm;
    use crate::model::features::round_data;
    use crate::model::{PolicyConfig, PolicyNetwork, Variant};
    use crate::rng::Rng;

    /// Replaces every float tensor of a module with values from the core's seeded generator
    /// (variances positive), so that a test's network is the same on every run whatever
    /// other tests draw meanwhile.
    struct Seeded(Rng, Vec<String>);

    impl Seeded {
        fn tensor<const D: usize>(&mut self, shape: [usize; D], low: f64, high: f64, device: &Device) -> Tensor<D> {
            let values: Vec<f32> = (0..shape.iter().product()).map(|_| self.0.uniform(low, high) as f32).collect();
            Tensor::from_data(TensorData::new(values, shape), device)
        }
    }

    impl ModuleMapper for Seeded {
        fn enter_module(&mut self, name: &str, _: &str) {
            self.1.push(name.to_string());
        }

        fn exit_module(&mut self, _: &str, _: &str) {
            self.1.pop();
        }

        fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
            let (id, tensor, _) = param.consume();
            let device = tensor.device();
            let (low, high) = if self.1.last().is_some_and(|n| n.contains("var")) { (0.5, 2.0) } else { (-0.4, 0.4) };
            Param::initialized(id, self.tensor(tensor.dims(), low, high, &device))
        }
    }

    /// Small networks of every decoder the variants build: PHA or not, the distance prior
    /// (with the density prior or not) or not, per-round statistics or not (made up, as
    /// calibration would leave them), the masked glimpse or not.
    fn networks(device: &Device) -> Vec<(String, PolicyConfig, PolicyNetwork)> {
        let mut out = Vec::new();
        let mut seeded = Seeded(Rng::seed_from(31), Vec::new());
        for (variant, prior, by_round, masked, density) in [
            (Variant::C2tJa, true, false, false, false),
            (Variant::C2tJa, false, true, false, false),
            (Variant::C2tJa, true, false, true, false),
            (Variant::NoPha, true, false, false, false),
            (Variant::AmJoint, false, false, true, false),
            (Variant::C2tJa, true, false, true, true),
        ] {
            let config = PolicyConfig::variant(variant)
                .with_d_model(32)
                .with_n_heads(4)
                .with_d_ff(32)
                .with_n_layers(1)
                .with_distance_prior(Some(prior))
                .with_density_prior(Some(density))
                .with_masked_glimpse(Some(masked));
            let mut network = config.init(device).unwrap().map(&mut seeded);
            // Running statistics are not parameters: these replace a fresh norm's identity.
            let norm = network.decoder.batch_norm_mut();
            norm.running_mean = RunningState::new(seeded.tensor([32], -0.5, 0.5, device));
            norm.running_var = RunningState::new(seeded.tensor([32], 0.5, 2.0, device));
            if by_round {
                let mean = seeded.tensor([3, 32], -0.5, 0.5, device);
                let var = seeded.tensor([3, 32], 0.5, 2.0, device);
                network.decoder.set_round_norm(Some(RoundNorm::from_statistics(mean, var)));
            }
            out.push((
                format!("{variant:?}, prior {prior}, density {density}, by round {by_round}, masked glimpse {masked}"),
                config,
                network,
            ));
        }
        out
    }

    /// A batch of mixed sizes (the smaller padded), one instance of each structure.
    fn batch() -> Vec<Instance> {
        (0..4)
            .map(|i| {
                generate(&GeneratorConfig::new(Structure::ALL[i], 6 + 5 * i, 2 + i % 3, 1.8), 21, i as u64).unwrap()
            })
            .collect()
    }

    /// The host's logits are burn's at every feasible pair, to rounding, round after round
    /// of episodes played by the host's own picks, for every kind of decoder, greedy and
    /// sampled, with and without `return_when_stuck`, under full information and partial
    /// observability; and the host's picks are those burn's logits give, except where two
    /// pairs tie to rounding (where the two may break the tie differently, so that a plan
    /// can differ from burn's without either pick being worse).
    #[test]
    fn host_rounds_are_burns_rounds_to_rounding() {
        let device = Device::flex();
        let instances = batch();
        let refs: Vec<&Instance> = instances.iter().collect();
        let (batch, nodes, uavs) = super::super::batch_shape(&refs).unwrap();
        let shape = [batch, uavs, nodes];
        let partial = EnvOptions { perception_radius: Some(0.4) };
        let (mut rounds, mut ties) = (0, 0);
        for (name, config, network) in networks(&device) {
            let cases = [EnvOptions::default(), partial].into_iter().flat_map(|options| {
                [Selection::Greedy, Selection::sample(5)]
                    .into_iter()
                    .flat_map(move |selection| [false, true].map(|stuck| (options, selection, stuck)))
            });
            for (options, selection, stuck) in cases {
                let case = format!("{name}, {options:?}, {selection:?}, return_when_stuck {stuck}");
                let mut envs: Vec<Env<'_>> = instances.iter().map(|i| Env::new(i, options)).collect();
                let (mut ours_noise, mut theirs_noise) = (None, None);
                let mut round = 0;
                while !envs.iter().all(Env::is_done) {
                    round += 1;
                    let (encoded, _) = encode_episodes(&network, &config, &envs, &device);
                    let (host, encoding) =
                        block_on(HostDecoder::read(network.decoder.round_weights(), &encoded)).unwrap();
                    let data = round_data(&envs, uavs, nodes);
                    let ours = host.logits(&encoding, &data, round, shape);
                    let inputs = data.to_tensors(round, batch, uavs, nodes, &device);
                    let theirs = network.round(&encoded, inputs).logits.into_data().try_to_vec::<f32>().unwrap();
                    for (k, (&a, &b)) in ours.iter().zip(&theirs).enumerate() {
                        if data.feasible[k] {
                            assert!((a - b).abs() <= 1e-5, "{case}, round {round}, entry {k}: {a} against {b}");
                        }
                    }
                    let pick = |logits: &[f32], noise| {
                        allocate_on_host(logits, &data.feasible, shape, selection, noise, stuck)
                    };
                    let (mine, burns) = (pick(&ours, &mut ours_noise), pick(&theirs, &mut theirs_noise));
                    for b in 0..batch {
                        let row = b * uavs..(b + 1) * uavs;
                        let Some(k) = row.clone().find(|&k| mine[k] != burns[k]) else { continue };
                        // The first pick on which they part: both pairs open, their logits
                        // within rounding of each other under either computation.
                        let (p, q) = (mine[k] as usize + b * uavs * nodes, burns[k] as usize + b * uavs * nodes);
                        assert!(
                            mine[k] >= 0 && burns[k] >= 0 && (ours[p] - ours[q]).abs() <= 1e-5,
                            "{case}, round {round}, instance {b}: pick {} of the host against {} of burn",
                            mine[k],
                            burns[k]
                        );
                        ties += 1;
                    }
                    apply_round(&mut envs, &mine, uavs, nodes).unwrap();
                    rounds += 1;
                }
                // An untrained network sends its UAVs home at once unless the rule keeps them out.
                assert!(round > 1 || !stuck, "{case}: the episodes last more than a round");
            }
        }
        // Ties to rounding are rare.
        eprintln!("{ties} ties to rounding in {rounds} rounds");
        assert!(ties * 20 <= rounds, "{ties} ties in {rounds} rounds");
    }
}
