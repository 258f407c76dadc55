//! BatchNorm calibration of a saved model on batches of its training mix.

use burn::prelude::*;

use crate::model::calibrate::{calibrate_batch_norm, calibrate_batch_norm_by_round};
use crate::model::store::{self};
use crate::model::PolicyConfig;

use super::{calibration_batches, TrainConfig, TrainError};

/// A model file with its BatchNorm statistics calibrated on `batches` batches of the
/// config's data mix ([`calibration_batches`]); the weights and the configuration are the
/// file's (`by_round` sets the configuration's `round_statistics`: the decoder then keeps
/// each round's statistics, see [`calibrate_batch_norm_by_round`]), and the header's
/// metadata records the calibration.
pub fn calibrate_model(
    bytes: &[u8],
    config: &TrainConfig,
    batches: usize,
    by_round: bool,
    device: &Device,
) -> Result<Vec<u8>, TrainError> {
    if batches == 0 {
        return Err(TrainError::Config("calibration needs at least one batch".into()));
    }
    let training = device.clone().autodiff();
    let (mut header, network) = store::from_bytes(bytes, &training)?;
    let data = calibration_batches(config, batches)?;
    let (policy_config, calibrated, by) = if by_round {
        let (policy_config, calibrated) = calibrate_batch_norm_by_round(&network, &header.config, &data, &training)?;
        let by = format!(", the decoder by round ({} rounds)", policy_config.round_statistics.unwrap_or(0));
        (policy_config, calibrated, by)
    } else {
        let plain = PolicyConfig { round_statistics: None, ..header.config.clone() };
        (plain, calibrate_batch_norm(&network, &header.config, &data, &training)?, String::new())
    };
    header.metadata.insert("batch_norm".into(), format!("{}{by}", calibration_note(config, batches)));
    Ok(store::to_bytes(&policy_config, &calibrated, header.metadata)?)
}

/// How a model's BatchNorm statistics were calibrated, for its file's metadata.
pub fn calibration_note(config: &TrainConfig, batches: usize) -> String {
    format!(
        "calibrated on {batches} batches of {} instances of the training mix, seed {}",
        config.batch_size, config.seed
    )
}
