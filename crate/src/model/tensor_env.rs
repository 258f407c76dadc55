//! The joint-allocation MDP of [`crate::mdp`] for a whole batch, on tensors of the
//! network's device: masks, steps and rewards without leaving the device.
//!
//! It follows the core's rules exactly (a UAV that has returned takes nothing; the base is
//! open to every UAV still flying; a task is open while it is not done, all its
//! prerequisites are done, and the leg there plus the way home fit the UAV's remaining
//! range), with one deliberate difference: the tensors are f32 where the core checks in
//! f64, so the range check here keeps a [`RANGE_MARGIN`] of slack. A pair this
//! environment opens is always open in the core; a pair within the margin of a UAV's
//! range may be open in the core and closed here. [`decode_on_device`] still replays every
//! decision through the core, so no plan rests on f32 arithmetic alone.
//!
//! Full information only: under partial observability the team's knowledge changes the
//! encoding between rounds, which the core's environment handles.
//!
//! [`decode_on_device`]: super::decode::decode_on_device

use burn::prelude::*;

use super::error::DecodeError;
use crate::instance::{Instance, BASE, RANGE_TOLERANCE};

/// The slack the f32 range check keeps below each UAV's range: far above the rounding
/// error of summing a route's legs in f32 (about 1e-6 for the longest routes here), far
/// below any distance that matters for planning.
pub const RANGE_MARGIN: f32 = 1e-4;

/// A batch of episodes on the device, padded to `nodes` nodes and `uavs` UAVs.
///
/// Padding nodes are never open; padding UAVs count as returned from the start, with zero
/// position and range, as [`super::features::round_data`] pads them.
#[derive(Debug, Clone)]
pub struct TensorEnv {
    /// `[batch, nodes, 2]`: node positions (zeros for padding).
    node_pos: Tensor<3>,
    /// `[batch, nodes]`: each node's distance to the base.
    home: Tensor<2>,
    /// `[batch, nodes, nodes]`: 1 where column `p` is a prerequisite of row `j`.
    prerequisites: Tensor<3>,
    /// `[batch, nodes]`: true for the instance's own tasks (not the base, not padding).
    task: Tensor<2, Bool>,
    /// `[batch, nodes]`: the reward of each task (zeros elsewhere).
    rewards: Tensor<2>,
    /// `[batch, uavs]`: each UAV's range (zero for padding).
    range: Tensor<2>,
    /// `[batch, uavs]`: true for padding UAVs.
    uav_padding: Tensor<2, Bool>,
    /// `[batch, uavs, 2]`: where each UAV is.
    pos: Tensor<3>,
    /// `[batch, uavs]`: distance flown so far.
    flown: Tensor<2>,
    /// `[batch, uavs]`: whether each UAV is back at the base for good (padding UAVs are).
    returned: Tensor<2, Bool>,
    /// `[batch, nodes]`: whether each task is done.
    completed: Tensor<2, Bool>,
    /// `[batch, uavs, nodes]`: each UAV's history, the base included for real UAVs.
    history: Tensor<3, Bool>,
}

/// The state of one UAV as the environment holds it, for comparison with the core's.
#[derive(Debug, Clone, PartialEq)]
pub struct UavView {
    pub pos: [f32; 2],
    pub flown: f32,
    pub returned: bool,
    pub history: Vec<bool>,
}

impl TensorEnv {
    /// The initial state of every instance: each UAV at the base with its full range.
    pub fn new(instances: &[&Instance], nodes: usize, uavs: usize, device: &Device) -> Self {
        let batch = instances.len();
        let mut node_pos = vec![0.0f32; batch * nodes * 2];
        let mut home = vec![0.0f32; batch * nodes];
        let mut prerequisites = vec![0.0f32; batch * nodes * nodes];
        let mut task = vec![false; batch * nodes];
        let mut rewards = vec![0.0f32; batch * nodes];
        let mut range = vec![0.0f32; batch * uavs];
        let mut uav_padding = vec![true; batch * uavs];
        let mut pos = vec![0.0f32; batch * uavs * 2];
        let mut history = vec![false; batch * uavs * nodes];
        for (b, instance) in instances.iter().enumerate() {
            let base = instance.base();
            for j in 0..instance.num_nodes() {
                let p = instance.pos(j);
                node_pos[(b * nodes + j) * 2..(b * nodes + j) * 2 + 2].copy_from_slice(&[p.x as f32, p.y as f32]);
                home[b * nodes + j] = p.distance(base) as f32;
                if j != BASE {
                    task[b * nodes + j] = true;
                    rewards[b * nodes + j] = instance.reward(j) as f32;
                    for &q in instance.prerequisites(j) {
                        prerequisites[(b * nodes + j) * nodes + q] = 1.0;
                    }
                }
            }
            for (u, uav) in instance.uavs().iter().enumerate() {
                let row = b * uavs + u;
                range[row] = uav.range as f32;
                uav_padding[row] = false;
                pos[row * 2..row * 2 + 2].copy_from_slice(&[base.x as f32, base.y as f32]);
                history[row * nodes + BASE] = true;
            }
        }
        let uav_padding = Tensor::<2, Bool>::from_data(TensorData::new(uav_padding, [batch, uavs]), device);
        Self {
            node_pos: Tensor::from_data(TensorData::new(node_pos, [batch, nodes, 2]), device),
            home: Tensor::from_data(TensorData::new(home, [batch, nodes]), device),
            prerequisites: Tensor::from_data(TensorData::new(prerequisites, [batch, nodes, nodes]), device),
            task: Tensor::from_data(TensorData::new(task, [batch, nodes]), device),
            rewards: Tensor::from_data(TensorData::new(rewards, [batch, nodes]), device),
            range: Tensor::from_data(TensorData::new(range, [batch, uavs]), device),
            returned: uav_padding.clone(),
            uav_padding,
            pos: Tensor::from_data(TensorData::new(pos, [batch, uavs, 2]), device),
            flown: Tensor::zeros([batch, uavs], device),
            completed: Tensor::from_data(TensorData::new(vec![false; batch * nodes], [batch, nodes]), device),
            history: Tensor::from_data(TensorData::new(history, [batch, uavs, nodes]), device),
        }
    }

    fn dims(&self) -> [usize; 3] {
        let [batch, uavs] = self.range.dims();
        let [_, nodes] = self.home.dims();
        [batch, uavs, nodes]
    }

    /// The feasibility mask `M_t`, `[batch, uavs, nodes]`.
    pub fn mask(&self) -> Tensor<3, Bool> {
        let [batch, uavs, nodes] = self.dims();
        let device = self.home.device();
        // A task is unlocked when it is not done and none of its prerequisites is undone.
        let undone = self.completed.clone().bool_not().float().reshape([batch, nodes, 1]);
        let missing = self.prerequisites.clone().matmul(undone).reshape([batch, nodes]);
        let unlocked = self.task.clone().bool_and(self.completed.clone().bool_not()).bool_and(missing.lower_elem(0.5));
        // The leg to each node and the way home must fit what is left of the range.
        let offset =
            self.pos.clone().reshape([batch, uavs, 1, 2]).sub(self.node_pos.clone().reshape([batch, 1, nodes, 2]));
        let leg = offset.clone().mul(offset).sum_dim(3).sqrt().reshape([batch, uavs, nodes]);
        let total =
            leg.add(self.flown.clone().reshape([batch, uavs, 1])).add(self.home.clone().reshape([batch, 1, nodes]));
        let limit = self.range.clone().add_scalar(RANGE_TOLERANCE as f32 - RANGE_MARGIN).reshape([batch, uavs, 1]);
        let in_range = total.lower_equal(limit);
        let flying = self.returned.clone().bool_not().reshape([batch, uavs, 1]);
        let tasks = in_range.bool_and(unlocked.reshape([batch, 1, nodes])).bool_and(flying.clone());
        let is_base = Tensor::<1, Int>::arange(0..nodes as i64, &device).equal_elem(BASE as i64).reshape([1, 1, nodes]);
        tasks.bool_or(flying.bool_and(is_base))
    }

    /// Each UAV's history, `[batch, uavs, nodes]`, the base included for real UAVs.
    pub fn history(&self) -> Tensor<3, Bool> {
        self.history.clone()
    }

    /// x, y and remaining range of every UAV, `[batch, uavs, 3]`, as the decoder takes them.
    pub fn uav_state(&self) -> Tensor<3> {
        let [batch, uavs, _] = self.dims();
        let remaining = self.range.clone().sub(self.flown.clone()).reshape([batch, uavs, 1]);
        Tensor::cat(vec![self.pos.clone(), remaining], 2)
    }

    /// True for padding UAVs, `[batch, uavs]`.
    pub fn uav_padding(&self) -> Tensor<2, Bool> {
        self.uav_padding.clone()
    }

    /// Whether each episode is over (every UAV back at the base), `[batch]`.
    pub fn done(&self) -> Tensor<1, Bool> {
        let [batch, _, _] = self.dims();
        self.returned.clone().bool_not().any_dim(1).bool_not().reshape([batch])
    }

    /// The reward collected so far by each episode, `[batch]`.
    pub fn reward(&self) -> Tensor<1> {
        let [batch, _, _] = self.dims();
        self.completed.clone().float().mul(self.rewards.clone()).sum_dim(1).reshape([batch])
    }

    /// Applies a joint action: `assignment[b][u]` is the node UAV `u` flies to, or -1 for
    /// a UAV that takes nothing (returned, padding, or a finished episode). The action must
    /// be feasible under [`TensorEnv::mask`]; decoding guarantees it, and the replay through
    /// the core checks it.
    pub fn step(&mut self, assignment: Tensor<2, Int>) {
        let [batch, uavs, nodes] = self.dims();
        let device = self.home.device();
        let moves = assignment.clone().greater_equal_elem(0);
        let node = assignment.clamp_min(0);
        let target = self.node_pos.clone().gather(1, node.clone().reshape([batch, uavs, 1]).repeat_dim(2, 2));
        let offset = target.clone().sub(self.pos.clone());
        let leg = offset.clone().mul(offset).sum_dim(2).sqrt().reshape([batch, uavs]);
        self.flown = self.flown.clone().add(leg.mul(moves.clone().float()));
        self.pos = self.pos.clone().mask_where(moves.clone().reshape([batch, uavs, 1]).repeat_dim(2, 2), target);
        let home = node.clone().equal_elem(BASE as i64);
        self.returned = self.returned.clone().bool_or(moves.clone().bool_and(home.clone()));
        let to_task = moves.bool_and(home.bool_not());
        let columns = Tensor::<1, Int>::arange(0..nodes as i64, &device)
            .reshape([1, 1, nodes])
            .repeat_dim(0, batch)
            .repeat_dim(1, uavs);
        let visited = columns
            .equal(node.reshape([batch, uavs, 1]).repeat_dim(2, nodes))
            .bool_and(to_task.reshape([batch, uavs, 1]).repeat_dim(2, nodes));
        self.history = self.history.clone().bool_or(visited.clone());
        self.completed = self.completed.clone().bool_or(visited.any_dim(1).reshape([batch, nodes]));
    }

    /// The state of every UAV and every task of episode `b`, read back (for tests and
    /// debugging: a synchronous read, which WebGPU in the browser cannot do).
    pub fn view(&self, b: usize) -> Result<(Vec<UavView>, Vec<bool>), DecodeError> {
        let [_, uavs, nodes] = self.dims();
        let read_error = |e| DecodeError::Read(format!("{e:?}"));
        let floats = |t: Tensor<3>| t.slice([b..b + 1]).into_data().try_to_vec::<f32>().map_err(read_error);
        let bools = |t: Tensor<3, Bool>| t.slice([b..b + 1]).into_data().try_to_vec::<bool>().map_err(read_error);
        let pos = floats(self.pos.clone())?;
        let history = bools(self.history.clone())?;
        let flown = floats(self.flown.clone().unsqueeze_dim(2))?;
        let returned = bools(self.returned.clone().unsqueeze_dim(2))?;
        let completed = bools(self.completed.clone().unsqueeze_dim(2))?;
        let views = (0..uavs)
            .map(|u| UavView {
                pos: [pos[2 * u], pos[2 * u + 1]],
                flown: flown[u],
                returned: returned[u],
                history: history[u * nodes..(u + 1) * nodes].to_vec(),
            })
            .collect();
        Ok((views, completed))
    }
}
