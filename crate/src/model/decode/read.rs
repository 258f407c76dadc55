//! Reading tensors back from the device in one read per round.

use burn::prelude::*;

use super::DecodeError;

/// Tensors to bring back from the device in one read: each is flattened, all are
/// concatenated, and the values come back split again in the order they were pushed.
#[derive(Default)]
pub(super) struct Reads {
    pub(super) tensors: Vec<Tensor<1>>,
    pub(super) lengths: Vec<usize>,
}

impl Reads {
    /// Adds a tensor; returns its index in the values [`Reads::read`] returns.
    pub(super) fn push<const D: usize>(&mut self, tensor: Tensor<D>) -> usize {
        let length = tensor.shape().num_elements();
        self.tensors.push(tensor.reshape([length]));
        self.lengths.push(length);
        self.tensors.len() - 1
    }

    /// Reads one tensor back, flattened.
    pub(super) async fn one<const D: usize>(tensor: Tensor<D>) -> Result<Vec<f32>, DecodeError> {
        let mut reads = Reads::default();
        reads.push(tensor);
        Ok(reads.read().await?.remove(0))
    }

    pub(super) async fn read(self) -> Result<Vec<Vec<f32>>, DecodeError> {
        if self.tensors.is_empty() {
            return Ok(Vec::new());
        }
        let data =
            Tensor::cat(self.tensors, 0).into_data_async().await.map_err(|e| DecodeError::Read(format!("{e:?}")))?;
        let values = data.convert::<f32>().try_into_vec::<f32>().map_err(|e| DecodeError::Read(format!("{e:?}")))?;
        let mut rest = values.as_slice();
        Ok(self
            .lengths
            .iter()
            .map(|&length| {
                let (head, tail) = rest.split_at(length);
                rest = tail;
                head.to_vec()
            })
            .collect())
    }
}
