//! `c2t label`: a labelled set for imitation, written batch by batch and resumed after the
//! last complete batch.

use std::io::{Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use c2t::train::{LabelHeader, LabelSet, TrainConfig};

use crate::files::read_input;

#[derive(clap::Args)]
pub struct LabelArgs {
    /// The training configuration whose data mix, seed and batch size the instances are
    /// drawn with.
    #[arg(long)]
    config: PathBuf,
    /// The labelled set (JSON lines). If it exists, labelling goes on after its last
    /// complete batch; its header must be the one this config and these iterations give.
    #[arg(long)]
    out: PathBuf,
    /// Instances to label in all, rounded up to whole batches.
    #[arg(long)]
    instances: usize,
    /// Search iterations per plan (default: the config's teacher_iterations).
    #[arg(long)]
    iterations: Option<usize>,
    /// Threads that solve a batch's instances side by side (the labels do not depend on how
    /// many).
    #[arg(long, default_value_t = 1)]
    threads: usize,
}

/// The labelled set a file holds, or what is wrong with it.
pub fn read_labels(path: &Path) -> Result<c2t::train::ReadLabels> {
    let text = read_input(&path.to_string_lossy())?;
    LabelSet::read(&text).with_context(|| path.display().to_string())
}

pub fn run(args: LabelArgs) -> Result<()> {
    let config = TrainConfig::from_toml(&read_input(&args.config.to_string_lossy())?)
        .with_context(|| args.config.display().to_string())?;
    if args.instances == 0 || args.threads == 0 {
        bail!("--instances and --threads must be at least 1");
    }
    let iterations = args.iterations.unwrap_or(config.teacher_iterations);
    if iterations == 0 {
        bail!("--iterations must be at least 1");
    }
    let header = LabelHeader::for_config(&config, iterations);
    let batches = args.instances.div_ceil(header.batch_size);
    let path = || args.out.display().to_string();
    // Read, truncated and appended through one handle that holds the file's lock, so that
    // a second `c2t label` on the same set is refused instead of appending the same
    // batches again. The lock goes with the process, however it ends.
    let mut file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&args.out)
        .with_context(path)?;
    match file.try_lock() {
        Ok(()) => {}
        Err(std::fs::TryLockError::WouldBlock) => bail!(
            "{} is being labelled by another process, which holds its lock: wait for it to end or stop it",
            args.out.display()
        ),
        Err(std::fs::TryLockError::Error(e)) => return Err(e).with_context(path),
    }
    let done = if file.metadata().with_context(path)?.len() > 0 {
        let read = read_labels(&args.out)?;
        if read.set.header != header {
            bail!(
                "{} was labelled with another data mix, seed, batch size or iteration count than {} with {iterations} \
                 iterations gives",
                args.out.display(),
                args.config.display()
            );
        }
        // An interrupted batch is dropped and labelled again.
        file.set_len(read.complete_len as u64).with_context(path)?;
        read.set.batches.len()
    } else {
        file.write_all(header.to_line().as_bytes()).with_context(path)?;
        0
    };
    file.seek(SeekFrom::End(0)).with_context(path)?;
    let started = Instant::now();
    for batch in done..batches {
        let labels = header.label_batch(batch, args.threads)?;
        let text: String = labels.iter().map(|l| l.to_line()).collect();
        file.write_all(text.as_bytes()).and_then(|()| file.sync_data()).with_context(path)?;
        let made = (batch + 1 - done) as f64;
        let left = started.elapsed().as_secs_f64() / made * (batches - batch - 1) as f64;
        eprint!("\rlabelled batch {}/{batches} | done in {left:.0}s   ", batch + 1);
    }
    let set = read_labels(&args.out)?.set;
    let (teacher, heuristic) = set.mean_rates();
    eprintln!(
        "\r{}: {} instances in {} batches; the teacher's ATCR {teacher:.2}%, the greedy heuristic's {heuristic:.2}%",
        args.out.display(),
        set.len(),
        set.batches.len()
    );
    Ok(())
}
