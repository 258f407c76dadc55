//! Weight averaging: an exponential moving average of a network's weights over the steps
//! of training (Polyak averaging).
//!
//! A policy trained with small batches drawn one family at a time moves with every step,
//! and the network at the end of an epoch is the one the last few batches left. The
//! average over many steps follows the trend of training without that jitter.

use burn::module::{ModuleMapper, ModuleVisitor, Param};
use burn::prelude::*;

use super::PolicyNetwork;

/// Moves every float tensor of `average` (the parameters and the BatchNorm running
/// statistics) the fraction `weight` of the way towards the corresponding tensor of
/// `current`: `average + weight * (current - average)`. Tensors correspond by their place
/// in the network, not by parameter id, because a network loaded from bytes (a resumed
/// checkpoint's average) has ids of its own; a tensor whose counterpart has another shape
/// is kept as it is. Nothing is tracked by autodiff.
pub fn move_average(average: PolicyNetwork, current: &PolicyNetwork, weight: f64) -> PolicyNetwork {
    let mut collect = Collect(Vec::new());
    current.visit(&mut collect);
    average.map(&mut Blend { current: collect.0.into_iter(), weight })
}

/// Every float tensor of a network in visiting order, detached.
struct Collect(Vec<(Vec<usize>, Tensor<1>)>);

impl ModuleVisitor for Collect {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let tensor = param.val().detach();
        let dims = tensor.dims().to_vec();
        let length = tensor.shape().num_elements();
        self.0.push((dims, tensor.reshape([length])));
    }
}

struct Blend {
    current: std::vec::IntoIter<(Vec<usize>, Tensor<1>)>,
    weight: f64,
}

impl ModuleMapper for Blend {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let Some((dims, current)) = self.current.next() else {
            return param;
        };
        if dims != param.dims() {
            return param;
        }
        let (id, average, _) = param.consume();
        let average = average.detach();
        let step = current.reshape(average.dims()).sub(average.clone()).mul_scalar(self.weight);
        Param::initialized(id, average.add(step))
    }
}
