//! `c2t generate` and `c2t presets`.

use std::path::Path;

use anyhow::{bail, Context, Result};
use c2t::generator::DependencyStats;
use c2t::{generate, GeneratorConfig, Preset, Structure};

use crate::files::{write_atomic, write_output};

#[derive(clap::Args)]
pub struct GenerateArgs {
    /// A preset from `c2t presets`, for instance T100U4; other size flags override it.
    #[arg(long)]
    preset: Option<String>,
    /// A family as `c2t bench --family` names it (a preset or T<m>U<n>[-<structure>][@<range>],
    /// for instance T100U4-divergent@2.0): with the same --seed, the instances that bench
    /// draws for it. Other size flags override it.
    #[arg(long, conflicts_with = "preset")]
    family: Option<String>,
    /// Dependency structure: mixed, long-chain, convergent or divergent.
    #[arg(long, value_parser = Structure::parse)]
    structure: Option<Structure>,
    /// Number of tasks.
    #[arg(long)]
    tasks: Option<usize>,
    /// Number of UAVs.
    #[arg(long)]
    uavs: Option<usize>,
    /// Flight range of every UAV.
    #[arg(long, allow_negative_numbers = true)]
    range: Option<f64>,
    /// Seed of the batch; instance i of a batch depends only on the seed and i.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Number of instances.
    #[arg(long, default_value_t = 1)]
    count: u64,
    /// A folder to write `NAME.json` files into, or `-` for standard output (one instance).
    #[arg(long, default_value = "-")]
    out: String,
}

impl GenerateArgs {
    /// The generator's configuration: the preset's or the family's, with the flags' changes.
    fn config(&self) -> Result<GeneratorConfig> {
        let mut config = match (&self.preset, &self.family) {
            (Some(name), _) => Preset::find(name)?.config(),
            (None, Some(name)) => c2t::bench::Family::parse(name)?.config,
            (None, None) => {
                let missing: Vec<&str> = [("--tasks", self.tasks.is_none()), ("--uavs", self.uavs.is_none())]
                    .iter()
                    .filter(|(_, absent)| *absent)
                    .map(|(flag, _)| *flag)
                    .collect();
                if !missing.is_empty() {
                    bail!("without --preset or --family, give {}", missing.join(" and "));
                }
                GeneratorConfig::new(Structure::Mixed, 0, 0, 1.8)
            }
        };
        config.structure = self.structure.unwrap_or(config.structure);
        config.tasks = self.tasks.unwrap_or(config.tasks);
        config.uavs = self.uavs.unwrap_or(config.uavs);
        config.range = self.range.unwrap_or(config.range);
        Ok(config)
    }
}

pub fn run(args: GenerateArgs) -> Result<()> {
    let config = args.config()?;
    if args.count == 0 {
        bail!("--count must be at least 1");
    }
    if args.out == "-" && args.count > 1 {
        bail!("more than one instance needs --out DIR");
    }
    let dir = Path::new(&args.out);
    if args.out != "-" {
        std::fs::create_dir_all(dir).with_context(|| dir.display().to_string())?;
    }
    let mut stats = Vec::new();
    for index in 0..args.count {
        let instance = generate(&config, args.seed, index)?;
        stats.push(DependencyStats::of(&instance));
        if args.out == "-" {
            write_output("-", &instance.to_json())?;
        } else {
            write_atomic(&dir.join(format!("{}.json", instance.name())), instance.to_json())?;
        }
    }
    let n = stats.len() as f64;
    eprintln!(
        "generated {} {} {} instance(s), range {}, seed {}: {:.1} dependencies on average, {:.0}% of tasks involved, longest path {} hops{}",
        args.count,
        config.size_label(),
        config.structure,
        config.range,
        args.seed,
        stats.iter().map(|s| s.dependencies as f64).sum::<f64>() / n,
        100.0 * stats.iter().map(|s| s.involved_fraction).sum::<f64>() / n,
        stats.iter().map(|s| s.longest_path).max().unwrap_or(0),
        if args.out == "-" { String::new() } else { format!(", written to {}", dir.display()) },
    );
    Ok(())
}

pub fn presets() -> Result<()> {
    println!("{:<20} {:<12} {:>6} {:>5} {:>6}", "preset", "structure", "tasks", "uavs", "range");
    for p in c2t::PRESETS {
        println!("{:<20} {:<12} {:>6} {:>5} {:>6}", p.name, p.structure, p.tasks, p.uavs, p.range);
    }
    Ok(())
}
