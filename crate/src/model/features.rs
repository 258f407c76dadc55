//! Input tensors from instances and MDP states.
//!
//! A batch may mix instance sizes: nodes are padded to the largest `m + 1` and UAVs to
//! the largest `n`. Padding nodes have zero features, no channels, and are masked in every
//! attention; padding UAVs are masked in the team self-attention and never feasible.

use burn::prelude::*;

use crate::causal::{BitMatrix, CausalChannels};
use crate::instance::{Instance, BASE};
use crate::mdp::Env;

/// The encoder's inputs for a batch.
#[derive(Debug, Clone)]
pub struct NodeInputs {
    /// x, y and reward per node, `[batch, nodes, 3]`.
    pub features: Tensor<3>,
    /// The causal operators `[succ_1, pred_1, ..., succ_R, pred_R]`,
    /// `[batch, 2R, nodes, nodes]`; absent when the model has no CGA.
    pub operators: Option<Tensor<4>>,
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
        let channels = 2 * hops;
        let mut dense = vec![0.0f32; batch * channels * nodes * nodes];
        for (b, instance) in instances.iter().enumerate() {
            let dependency = match visible {
                Some(v) => BitMatrix::dependency_among(instance, &v[b]),
                None => BitMatrix::dependency(instance),
            };
            let channels_of = CausalChannels::from_dependency(&dependency, hops);
            let n = instance.num_nodes();
            for r in 1..=hops {
                for (c, operator) in
                    [channels_of.successor_operator(r), channels_of.predecessor_operator(r)].iter().enumerate()
                {
                    let base = ((b * channels) + 2 * (r - 1) + c) * nodes * nodes;
                    for i in 0..n {
                        dense[base + i * nodes..base + i * nodes + n].copy_from_slice(&operator[i * n..(i + 1) * n]);
                    }
                }
            }
        }
        Tensor::from_data(TensorData::new(dense, [batch, channels, nodes, nodes]), device)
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
