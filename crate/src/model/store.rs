//! Saving and loading a model with its configuration.
//!
//! A model file (`.c2t`) is the magic bytes `C2TMODEL`, a little-endian `u32` length, a
//! JSON header of that length (`{"format": "c2t-model/1", "config": {...}, "metadata":
//! {...}}`), and the weights as burn's burnpack record. The header comes first so that a
//! file always builds the network it was saved from, and a mismatch is an error message,
//! not a panic. Loading works from bytes, so the browser needs no file system.

use std::collections::BTreeMap;

use burn::module::Module;
use burn::prelude::*;
use burn::store::ModuleRecord;
use burn::tensor::Bytes;
use serde::{Deserialize, Serialize};

use super::{PolicyConfig, PolicyNetwork};

/// The value of the header's `format` field.
pub const MODEL_FORMAT: &str = "c2t-model/1";
const MAGIC: &[u8; 8] = b"C2TMODEL";

/// The JSON header of a model file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelHeader {
    pub format: String,
    pub config: PolicyConfig,
    /// Free-form facts about the model (variant, training run, ...).
    #[serde(default)]
    pub metadata: BTreeMap<String, String>,
}

/// Why a model could not be saved or loaded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StoreError {
    #[error("not a c2t model file: it does not start with the bytes C2TMODEL")]
    NotAModel,
    #[error("the model file is truncated: {0}")]
    Truncated(&'static str),
    #[error("the model header is not valid: {0}")]
    Header(String),
    #[error("unknown model format {0:?}: expected \"{MODEL_FORMAT}\"")]
    UnknownFormat(String),
    #[error("the model's configuration is not valid: {0}")]
    Config(#[from] super::ConfigError),
    #[error("the weights do not fit the configuration in the header: {0}")]
    Weights(String),
}

/// Serializes a network and its configuration.
pub fn to_bytes(
    config: &PolicyConfig,
    network: &PolicyNetwork,
    metadata: BTreeMap<String, String>,
) -> Result<Vec<u8>, StoreError> {
    let header = ModelHeader { format: MODEL_FORMAT.to_string(), config: config.clone(), metadata };
    let header = serde_json::to_vec(&header).map_err(|e| StoreError::Header(e.to_string()))?;
    let weights = network.clone().into_record().into_bytes().map_err(|e| StoreError::Weights(e.to_string()))?;
    let mut bytes = Vec::with_capacity(12 + header.len() + weights.len());
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&(header.len() as u32).to_le_bytes());
    bytes.extend_from_slice(&header);
    bytes.extend_from_slice(&weights);
    Ok(bytes)
}

/// Reads only the header of a model file.
pub fn read_header(bytes: &[u8]) -> Result<(ModelHeader, &[u8]), StoreError> {
    let rest = bytes.strip_prefix(MAGIC.as_slice()).ok_or(StoreError::NotAModel)?;
    let (length, rest) = rest.split_at_checked(4).ok_or(StoreError::Truncated("no header length"))?;
    let length = u32::from_le_bytes(length.try_into().expect("four bytes")) as usize;
    let (header, weights) = rest.split_at_checked(length).ok_or(StoreError::Truncated("the header is cut short"))?;
    let header: ModelHeader = serde_json::from_slice(header).map_err(|e| StoreError::Header(e.to_string()))?;
    if header.format != MODEL_FORMAT {
        return Err(StoreError::UnknownFormat(header.format));
    }
    header.config.check()?;
    Ok((header, weights))
}

/// Builds the network a model file describes and loads its weights onto `device`.
pub fn from_bytes(bytes: &[u8], device: &Device) -> Result<(ModelHeader, PolicyNetwork), StoreError> {
    let (header, weights) = read_header(bytes)?;
    let network = header.config.init(device)?;
    let record = ModuleRecord::from_bytes(Bytes::from_bytes_vec(weights.to_vec()))
        .map_err(|e| StoreError::Weights(e.to_string()))?;
    let network = network.try_load_record(record).map_err(|e| StoreError::Weights(e.to_string()))?;
    Ok((header, network))
}
