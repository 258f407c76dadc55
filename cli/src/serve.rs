//! `c2t serve`: the planner page on localhost.

use std::path::PathBuf;

use anyhow::Result;

#[derive(clap::Args)]
pub struct ServeArgs {
    /// The port; 0 picks a free one.
    #[arg(long, default_value_t = 8080)]
    port: u16,
    /// The folder to serve: the repository root.
    #[arg(long, default_value = ".")]
    root: PathBuf,
}

pub fn run(args: ServeArgs) -> Result<()> {
    match c2t_serve::serve(&args.root, args.port)? {}
}
