//! What the inspection shows of one decoded instance: the encoder's layers, and each
//! round's probabilities before every pick and PHA weights.

use serde::Serialize;

use crate::mdp::Env;
use crate::model::decoder::EncodedNodes;
use crate::model::encoder::LayerInspection;
use crate::model::{PolicyConfig, PolicyNetwork};

use super::{DecodeError, Reads};

/// The inspection of one decoded instance: what a user looks at to see why the model did
/// what it did.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Inspection {
    /// Names of the CGA channels, in order (`succ-1`, `pred-1`, ...).
    pub channels: Vec<String>,
    /// One entry per encoder layer (of the last encoding, under partial observability).
    pub layers: Vec<LayerView>,
    /// One entry per round.
    pub rounds: Vec<RoundView>,
    /// The decoder's distance prior as `[w_leg, w_range]`, if it has one: every pair's
    /// logit gets `-(w_leg · leg + w_range · share of the remaining range)`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub distance_prior: Option<Vec<f32>>,
    /// The decoder's density prior as `[w_density, σ]`, if it has one: every task's logit
    /// also gets `w_density · ln(1 + Σ exp(-d / σ))` over the other open tasks.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub density_prior: Option<Vec<f32>>,
    /// Whether the network decodes under [`PolicyConfig::return_when_stuck`]: then a
    /// UAV's base is also closed while a task is open to it.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub return_when_stuck: bool,
}

/// One encoder layer's inspection.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct LayerView {
    /// `softmax(alpha)`, one weight per channel (empty without CGA).
    pub channel_weights: Vec<f32>,
    /// `softmax(beta)` as `[mha, cga]` (empty without CGA).
    pub mix: Vec<f32>,
    /// `message_norms[c][j]`: the norm of channel `c`'s message at node `j`.
    pub message_norms: Vec<Vec<f32>>,
    /// `attention[h][i][j]`: how much node `i` attends to node `j` in head `h`.
    pub attention: Vec<Vec<Vec<f32>>>,
}

/// One round's inspection.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct RoundView {
    /// `history_attention[u][j]`: UAV `u`'s PHA weight on node `j` of its history (empty
    /// without PHA).
    pub history_attention: Vec<Vec<f32>>,
    /// The pairs of the joint action, in the order they were picked.
    pub picks: Vec<PickView>,
}

/// One pick of a joint action.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct PickView {
    pub uav: usize,
    pub node: usize,
    /// `probabilities[u][j]`: the probability the policy gave the pair `(u, j)`.
    pub probabilities: Vec<Vec<f32>>,
}

pub(super) fn rows(values: &[f32], width: usize, take_rows: usize, take_columns: usize) -> Vec<Vec<f32>> {
    values.chunks(width).take(take_rows).map(|r| r[..take_columns].to_vec()).collect()
}

pub(super) fn round_view(
    env: &Env<'_>,
    choices: &[i64],
    history_attention: Option<&[f32]>,
    probabilities: &[&[f32]],
    nodes: usize,
) -> RoundView {
    let instance = env.instance();
    let (n, m1) = (instance.num_uavs(), instance.num_nodes());
    let history_attention = history_attention.map(|weights| rows(weights, nodes, n, m1)).unwrap_or_default();
    let mut picks = Vec::new();
    for (&choice, p) in choices.iter().zip(probabilities) {
        if choice >= 0 && !env.is_done() {
            let choice = choice as usize;
            picks.push(PickView { uav: choice / nodes, node: choice % nodes, probabilities: rows(p, nodes, n, m1) });
        }
    }
    RoundView { history_attention, picks }
}

pub(super) async fn inspection(
    config: &PolicyConfig,
    network: &PolicyNetwork,
    encoded: &EncodedNodes,
    layers: &[LayerInspection],
    rounds: Vec<RoundView>,
    m1: usize,
) -> Result<Inspection, DecodeError> {
    let [_, nodes, _] = encoded.nodes.dims();
    let hops = config.channel_hops().unwrap_or(0);
    let channels = (1..=hops).flat_map(|r| [format!("succ-{r}"), format!("pred-{r}")]).collect();
    // Everything inspected of the encoder comes back in one read.
    let mut reads = Reads::default();
    let mut at = Vec::with_capacity(layers.len());
    for layer in layers {
        let attention = reads.push(layer.attention.clone().slice([0..1]));
        let norms =
            layer.message_norms.as_ref().map(|norms| (norms.dims()[1], reads.push(norms.clone().slice([0..1]))));
        let weights = layer.channel_weights.clone().map(|w| reads.push(w));
        let mix = layer.mix.clone().map(|m| reads.push(m));
        at.push((attention, norms, weights, mix));
    }
    let prior = network.decoder.distance_prior().map(|prior| reads.push(prior.weights()));
    let density = network.decoder.density_prior().map(|prior| reads.push(prior.weight()));
    let values = reads.read().await?;
    let views = at
        .into_iter()
        .map(|(attention, norms, weights, mix)| LayerView {
            channel_weights: weights.map(|i| values[i].clone()).unwrap_or_default(),
            mix: mix.map(|i| values[i].clone()).unwrap_or_default(),
            message_norms: norms.map(|(c, i)| rows(&values[i], nodes, c, m1)).unwrap_or_default(),
            attention: values[attention].chunks(nodes * nodes).map(|head| rows(head, nodes, m1, m1)).collect(),
        })
        .collect();
    Ok(Inspection {
        channels,
        layers: views,
        rounds,
        distance_prior: prior.map(|i| values[i].clone()),
        density_prior: density.map(|i| vec![values[i][0], crate::model::decoder::DENSITY_PRIOR_RADIUS]),
        return_when_stuck: config.returns_when_stuck(),
    })
}
