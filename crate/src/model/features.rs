//! Input tensors from instances and MDP states.
//!
//! A batch may mix instance sizes: nodes are padded to the largest `m + 1` and UAVs to
//! the largest `n`. Padding nodes have zero features, no channels, and are masked in every
//! attention; padding UAVs are masked in the team self-attention and never feasible.

use burn::prelude::*;
use burn::tensor::IndexingUpdateOp;

use crate::causal::{BitMatrix, CausalChannels};
use crate::instance::{Instance, BASE};
use crate::mdp::Env;

/// The encoder's inputs for a batch.
#[derive(Debug, Clone)]
pub struct NodeInputs {
    /// x, y and reward per node, `[batch, nodes, 3]`.
    pub features: Tensor<3>,
    /// The causal operators `[succ_1, pred_1, ..., succ_R, pred_R]` of every instance;
    /// absent when the model has no CGA.
    pub operators: Option<CausalOperators>,
    /// True for padding nodes, `[batch, nodes]`.
    pub padding: Tensor<2, Bool>,
}

/// The encoder's inputs. `visible[b][j]` hides node `j` of instance `b` (partial
/// observability: unknown tasks are treated as padding and their dependencies dropped);
/// `None` shows everything.
pub fn node_inputs(
    instances: &[&Instance],
    visible: Option<&[Vec<bool>]>,
    hops: Option<usize>,
    nodes: usize,
    device: &Device,
) -> NodeInputs {
    let batch = instances.len();
    let mut features = vec![0.0f32; batch * nodes * 3];
    let mut padding = vec![true; batch * nodes];
    for (b, instance) in instances.iter().enumerate() {
        for j in 0..instance.num_nodes() {
            if visible.is_some_and(|v| !v[b][j]) {
                continue;
            }
            let p = instance.pos(j);
            let at = (b * nodes + j) * 3;
            features[at..at + 3].copy_from_slice(&[p.x as f32, p.y as f32, instance.reward(j) as f32]);
            padding[b * nodes + j] = false;
        }
    }
    let operators = hops.map(|hops| {
        let channels_of: Vec<CausalChannels> = instances
            .iter()
            .enumerate()
            .map(|(b, instance)| causal_channels(instance, visible.map(|v| v[b].as_slice()), hops))
            .collect();
        CausalOperators::new(&channels_of, nodes, device)
    });
    NodeInputs {
        features: Tensor::from_data(TensorData::new(features, [batch, nodes, 3]), device),
        operators,
        padding: Tensor::from_data(TensorData::new(padding, [batch, nodes]), device),
    }
}

/// The decoder's inputs for the current round of each environment, as host vectors; see
/// [`super::decoder::RoundInputs`] for the layout.
pub struct RoundData {
    pub uav_state: Vec<f32>,
    pub feasible: Vec<bool>,
    pub history: Vec<bool>,
    pub uav_padding: Vec<bool>,
}

/// An instance's causal channels among the nodes `visible` shows (all without it).
fn causal_channels(instance: &Instance, visible: Option<&[bool]>, hops: usize) -> CausalChannels {
    let dependency = match visible {
        Some(visible) => BitMatrix::dependency_among(instance, visible),
        None => BitMatrix::dependency(instance),
    };
    CausalChannels::from_dependency(&dependency, hops)
}

/// The causal operators of a batch, `[batch, 2R, nodes, nodes]` in the order `[succ_1,
/// pred_1, ..., succ_R, pred_R]`, kept as the list of their nonzero entries.
///
/// The operators are sparse (a task has a few successors and predecessors at each hop),
/// and a dense product would spend most of its work on zeros. Entry `k` says that row
/// `targets[k]` of the propagated messages gets `weights[k]` times row `sources[k]` of the
/// messages, both rows of the messages flattened to `[batch * 2R * nodes, d]`. Each target
/// row's entries are listed by ascending source, so that a row sums its terms in the order
/// of a dense product's inner loop (a product that fuses each multiply and add may still
/// round differently, by an ulp or so). A batch without any dependency holds one entry of
/// weight zero, so that the propagation's shapes and gradients are those of any batch.
#[derive(Debug, Clone)]
pub struct CausalOperators {
    /// `[batch, 2R, nodes, nodes]`, the operators' shape as dense matrices.
    shape: [usize; 4],
    /// `[entries]`
    sources: Tensor<1, Int>,
    /// `[entries]`
    targets: Tensor<1, Int>,
    /// `[entries, 1]`
    weights: Tensor<2>,
}

impl CausalOperators {
    /// The operators of each instance's channels, padded to `nodes` nodes (padding nodes
    /// have no entries).
    pub fn new(channels_of: &[CausalChannels], nodes: usize, device: &Device) -> Self {
        let hops = channels_of.first().map_or(1, CausalChannels::max_hops);
        let channels = 2 * hops;
        let (mut sources, mut targets, mut weights) = (Vec::new(), Vec::new(), Vec::new());
        for (b, channels_of) in channels_of.iter().enumerate() {
            let n = channels_of.size();
            for r in 1..=hops {
                let exact = channels_of.exact(r);
                let successors = ((b * channels) + 2 * (r - 1)) * nodes;
                let predecessors = successors + nodes;
                // The predecessor operator is the successor operator's transpose: row `j`
                // gets `1 / degree(i)` of each `i` that has `j` among its successors.
                let mut columns: Vec<Vec<(usize, f32)>> = vec![Vec::new(); n];
                for i in 0..n {
                    let degree = exact.row_count(i);
                    if degree == 0 {
                        continue;
                    }
                    let weight = 1.0 / degree as f32;
                    for j in exact.row_ones(i) {
                        targets.push((successors + i) as i64);
                        sources.push((successors + j) as i64);
                        weights.push(weight);
                        columns[j].push((i, weight));
                    }
                }
                for (j, column) in columns.iter().enumerate() {
                    for &(i, weight) in column {
                        targets.push((predecessors + j) as i64);
                        sources.push((predecessors + i) as i64);
                        weights.push(weight);
                    }
                }
            }
        }
        if weights.is_empty() {
            (sources, targets, weights) = (vec![0], vec![0], vec![0.0]);
        }
        let entries = weights.len();
        Self {
            shape: [channels_of.len(), channels, nodes, nodes],
            sources: Tensor::from_data(TensorData::new(sources, [entries]), device),
            targets: Tensor::from_data(TensorData::new(targets, [entries]), device),
            weights: Tensor::from_data(TensorData::new(weights, [entries, 1]), device),
        }
    }

    /// `[batch, 2R, nodes, nodes]`, the operators' shape as dense matrices.
    pub fn dims(&self) -> [usize; 4] {
        self.shape
    }

    /// Applies every operator to its channel's messages.
    ///
    /// # Shapes
    /// - messages: `[batch * 2R * nodes, d]`, channel `c` of instance `b` in rows
    ///   `(b * 2R + c) * nodes ..`
    /// - output: the same
    pub fn propagate(&self, messages: Tensor<2>) -> Tensor<2> {
        let [rows, d] = messages.dims();
        let terms = messages.clone().select(0, self.sources.clone()).mul(self.weights.clone());
        Tensor::<2>::zeros([rows, d], &messages.device()).select_assign(
            0,
            self.targets.clone(),
            terms,
            IndexingUpdateOp::Add,
        )
    }
}

/// Reads the round's inputs off the MDPs, padded to `uavs` UAVs and `nodes` nodes.
pub fn round_data(envs: &[Env<'_>], uavs: usize, nodes: usize) -> RoundData {
    let batch = envs.len();
    let mut data = RoundData {
        uav_state: vec![0.0; batch * uavs * 3],
        feasible: vec![false; batch * uavs * nodes],
        history: vec![false; batch * uavs * nodes],
        uav_padding: vec![true; batch * uavs],
    };
    for (b, env) in envs.iter().enumerate() {
        let mask = env.mask();
        for (u, uav) in env.state().uavs.iter().enumerate() {
            let row = b * uavs + u;
            data.uav_padding[row] = false;
            data.uav_state[row * 3..row * 3 + 3].copy_from_slice(&[
                uav.pos.x as f32,
                uav.pos.y as f32,
                uav.remaining() as f32,
            ]);
            let at = row * nodes;
            for (j, &open) in mask.row(u).iter().enumerate() {
                data.feasible[at + j] = open;
            }
            data.history[at + BASE] = true;
            for &task in &uav.history {
                data.history[at + task] = true;
            }
        }
    }
    data
}

impl RoundData {
    /// Moves the round's inputs to the device.
    pub fn to_tensors(
        &self,
        round: usize,
        batch: usize,
        uavs: usize,
        nodes: usize,
        device: &Device,
    ) -> super::decoder::RoundInputs {
        super::decoder::RoundInputs {
            uav_state: Tensor::from_data(TensorData::new(self.uav_state.clone(), [batch, uavs, 3]), device),
            feasible: Tensor::from_data(TensorData::new(self.feasible.clone(), [batch, uavs, nodes]), device),
            history: Tensor::from_data(TensorData::new(self.history.clone(), [batch, uavs, nodes]), device),
            uav_padding: Tensor::from_data(TensorData::new(self.uav_padding.clone(), [batch, uavs]), device),
            round,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generator::{generate, GeneratorConfig, Structure};

    /// The sparse operators propagate what the dense operators of [`CausalChannels`] do:
    /// for every structure, a batch of mixed sizes (the smaller padded), partial
    /// visibility, and a batch without dependencies, each propagated row is the dense
    /// operator's row times the messages.
    #[test]
    fn sparse_operators_propagate_as_the_dense_ones() {
        let device = Device::flex();
        let hops = 3;
        let instances: Vec<Instance> = (0..4)
            .map(|i| generate(&GeneratorConfig::new(Structure::ALL[i], 12 + 5 * i, 2, 1.6), 7, i as u64).unwrap())
            .collect();
        let free = &instances[1];
        let free = Instance::new("free", free.base(), free.tasks().to_vec(), Vec::new(), free.uavs().to_vec()).unwrap();
        let refs: Vec<&Instance> = instances.iter().collect();
        let hidden: Vec<Vec<bool>> =
            instances.iter().map(|i| (0..i.num_nodes()).map(|j| j % 3 != 2).collect()).collect();
        for (batch, visible) in
            [(refs.clone(), None), (refs.clone(), Some(hidden.as_slice())), (vec![&free, &free], None)]
        {
            let nodes = batch.iter().map(|i| i.num_nodes()).max().unwrap();
            let operators = node_inputs(&batch, visible, Some(hops), nodes, &device).operators.unwrap();
            let (channels, d) = (2 * hops, 3);
            let rows = batch.len() * channels * nodes;
            assert_eq!(operators.dims(), [batch.len(), channels, nodes, nodes]);
            let messages: Vec<f32> = (0..rows * d).map(|k| ((k * 37 % 101) as f32 - 50.0) / 25.0).collect();
            let propagated = operators
                .propagate(Tensor::from_data(TensorData::new(messages.clone(), [rows, d]), &device))
                .into_data()
                .try_to_vec::<f32>()
                .unwrap();
            for (b, instance) in batch.iter().enumerate() {
                let channels_of = causal_channels(instance, visible.map(|v| v[b].as_slice()), hops);
                let n = instance.num_nodes();
                for r in 1..=hops {
                    let dense = [channels_of.successor_operator(r), channels_of.predecessor_operator(r)];
                    for (c, operator) in dense.iter().enumerate() {
                        let block = (b * channels + 2 * (r - 1) + c) * nodes;
                        for i in 0..nodes {
                            for k in 0..d {
                                // Padding rows (`i >= n`) propagate nothing.
                                let expected: f32 = if i < n {
                                    (0..n).map(|j| operator[i * n + j] * messages[(block + j) * d + k]).sum()
                                } else {
                                    0.0
                                };
                                let got = propagated[(block + i) * d + k];
                                assert!(
                                    (got - expected).abs() <= 1e-5,
                                    "instance {b}, hop {r}, channel {c}, row {i}: {got} against {expected}"
                                );
                            }
                        }
                    }
                }
            }
        }
    }
}
