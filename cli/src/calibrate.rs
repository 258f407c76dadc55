//! `c2t calibrate`: a model's BatchNorm statistics recomputed as plain means.

use std::path::PathBuf;

use anyhow::{Context, Result};
use c2t::model::backend::DeviceChoice;
use c2t::train::TrainConfig;

use crate::files::{open_device, read_input, write_atomic};

#[derive(clap::Args)]
pub struct CalibrateArgs {
    /// The model to calibrate.
    #[arg(long)]
    model: PathBuf,
    /// A training configuration (TOML) whose data mix, batch size and seed the
    /// calibration batches are drawn with: the model's own, from its run folder or card.
    #[arg(long)]
    config: PathBuf,
    /// Number of calibration batches.
    #[arg(long, default_value_t = 16)]
    batches: usize,
    /// Also keep the decoder's statistics round by round (see `RoundNorm`): each round
    /// is normalized at inference as training normalizes it, with that round's statistics.
    #[arg(long)]
    by_round: bool,
    /// Where to write the calibrated model (may be `--model` itself).
    #[arg(long)]
    out: PathBuf,
}

pub fn run(args: CalibrateArgs, device: DeviceChoice) -> Result<()> {
    let bytes = std::fs::read(&args.model).with_context(|| args.model.display().to_string())?;
    let config = TrainConfig::from_toml(&read_input(&args.config.to_string_lossy())?)
        .with_context(|| args.config.display().to_string())?;
    let calibrated = c2t::train::calibrate_model(&bytes, &config, args.batches, args.by_round, &open_device(device)?)
        .with_context(|| args.model.display().to_string())?;
    write_atomic(&args.out, calibrated)?;
    eprintln!("calibrated {} on {} batches; wrote {}", args.model.display(), args.batches, args.out.display());
    Ok(())
}
