//! Why decoding failed.

use crate::mdp::MdpError;

/// Why decoding failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecodeError {
    #[error(transparent)]
    Mdp(#[from] MdpError),
    #[error("nothing to decode: the batch is empty")]
    EmptyBatch,
    #[error("reading the chosen pairs back from the device failed: {0}")]
    Read(String),
    #[error("the device's environment and the core's MDP disagree on when episode {0} ends")]
    Disagreement(usize),
    #[error(
        "rounds cannot be scored side by side: the decoder normalizes each round with that round's batch \
         statistics (freeze them with [model] frozen_decoder_statistics = true)"
    )]
    RoundsDependent,
    #[error("episodes decoded together must all be after the same number of rounds")]
    MixedRounds,
    #[error("a beam search needs a width and an expansion of at least 1 each")]
    EmptyBeam,
}
