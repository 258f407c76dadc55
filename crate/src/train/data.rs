//! The data mix: what a `[[data]]` entry of a config may say, the sampler that draws a
//! batch's generator parameters from it, and the validation, training and calibration
//! batches, every one fixed by the seed.

use serde::{Deserialize, Serialize};

use crate::generator::{generate, BasePlacement, GeneratorConfig, Layout, Structure};
use crate::instance::Instance;
use crate::rng::derive_seed;

use super::{TrainConfig, TrainError};

/// One kind of training instance in the data mix. Each field is one value, or (where it
/// says so) a range `[low, high]` or a list drawn from anew for every batch, so that one
/// spec can cover a wide distribution of sizes, teams and layouts; every instance of a
/// batch shares the batch's draw.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DataSpec {
    /// mixed, long-chain, convergent or divergent, or a list of them.
    pub structure: OneOf<String>,
    /// Tasks, or `[low, high]` (inclusive).
    pub tasks: Span<usize>,
    /// UAVs, or `[low, high]` (inclusive).
    pub uavs: Span<usize>,
    /// Every UAV's range, or `[low, high]`.
    pub range: Span<f64>,
    /// Where the tasks lie (disk, square, clusters, ring), or a list. Default disk.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub layout: Option<OneOf<String>>,
    /// Where the base lies (annulus, anywhere, centre), or a list. Default annulus.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub base: Option<OneOf<String>>,
    /// The probability that a task anchors a dependency pattern (0 to 1), or `[low,
    /// high]`. Default the paper's 0.6.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deps: Option<Span<f64>>,
    /// The longest dependency chains, in hops, or `[low, high]`. Default the paper's 3.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub depth: Option<Span<usize>>,
    /// Relative share of the batches. Default 1.
    #[serde(default = "one")]
    pub weight: f64,
}

/// One value, or an inclusive range `[low, high]` drawn from uniformly.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Span<T> {
    One(T),
    Range([T; 2]),
}

impl<T: Copy + PartialOrd> Span<T> {
    /// The lowest and highest values.
    pub(super) fn bounds(&self) -> (T, T) {
        match *self {
            Span::One(v) => (v, v),
            Span::Range([a, b]) => (a, b),
        }
    }
}

/// One value, or a list drawn from uniformly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum OneOf<T> {
    One(T),
    Any(Vec<T>),
}

impl<T: Clone> OneOf<T> {
    pub(super) fn values(&self) -> Vec<T> {
        match self {
            OneOf::One(v) => vec![v.clone()],
            OneOf::Any(vs) => vs.clone(),
        }
    }
}

pub(super) fn one() -> f64 {
    1.0
}

/// What is wrong with a `[[data]]` entry.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DataError {
    #[error("{0}: the list is empty")]
    EmptyList(&'static str),
    #[error(transparent)]
    UnknownName(#[from] crate::names::UnknownName),
    #[error("{what}: [{low}, {high}] is not a range from low to high")]
    NotARange { what: &'static str, low: String, high: String },
    #[error("deps must lie from 0 to 1")]
    DepsOutside,
    #[error("depth must be at least 1 hop")]
    NoDepth,
}

/// The values a list of names stands for (`default` alone when there is no list), or what
/// is wrong with it.
pub(super) fn parsed<T>(
    names: Option<&OneOf<String>>,
    default: T,
    what: &'static str,
    parse: impl Fn(&str) -> Result<T, crate::names::UnknownName>,
) -> Result<Vec<T>, DataError> {
    let Some(names) = names else { return Ok(vec![default]) };
    let names = names.values();
    if names.is_empty() {
        return Err(DataError::EmptyList(what));
    }
    Ok(names.iter().map(|n| parse(n)).collect::<Result<_, _>>()?)
}

/// `(low, high)` when `low <= high` (which no NaN is), else what is wrong with it.
pub(super) fn low_high<T: PartialOrd + Copy + std::fmt::Display>(
    (a, b): (T, T),
    what: &'static str,
) -> Result<(T, T), DataError> {
    if a <= b {
        Ok((a, b))
    } else {
        Err(DataError::NotARange { what, low: a.to_string(), high: b.to_string() })
    }
}

/// A [`DataSpec`] with its names parsed and its ranges checked: what a batch draws from.
#[derive(Debug, Clone, PartialEq)]
pub struct DataSampler {
    structures: Vec<Structure>,
    tasks: (usize, usize),
    uavs: (usize, usize),
    range: (f64, f64),
    layouts: Vec<Layout>,
    bases: Vec<BasePlacement>,
    deps: (f64, f64),
    depth: (usize, usize),
    /// Relative share of the batches.
    pub weight: f64,
}

impl DataSampler {
    pub(super) fn new(spec: &DataSpec) -> Result<Self, DataError> {
        let structures = parsed(Some(&spec.structure), Structure::Mixed, "structure", Structure::parse)?;
        let layouts = parsed(spec.layout.as_ref(), Layout::Disk, "layout", Layout::parse)?;
        let bases = parsed(spec.base.as_ref(), BasePlacement::Annulus, "base", BasePlacement::parse)?;
        let paper = GeneratorConfig::new(Structure::Mixed, 1, 1, 1.0);
        let deps =
            low_high(spec.deps.map_or((paper.anchor_probability, paper.anchor_probability), |d| d.bounds()), "deps")?;
        if !(0.0..=1.0).contains(&deps.0) || !(0.0..=1.0).contains(&deps.1) {
            return Err(DataError::DepsOutside);
        }
        let depth = low_high(spec.depth.map_or((paper.rings - 1, paper.rings - 1), |d| d.bounds()), "depth")?;
        if depth.0 == 0 {
            return Err(DataError::NoDepth);
        }
        Ok(Self {
            structures,
            tasks: low_high(spec.tasks.bounds(), "tasks")?,
            uavs: low_high(spec.uavs.bounds(), "uavs")?,
            range: low_high(spec.range.bounds(), "range")?,
            layouts,
            bases,
            deps,
            depth,
            weight: spec.weight,
        })
    }

    /// A generator configuration drawn from the spec. A field with one value draws
    /// nothing, so a spec of single values takes no draws at all.
    pub(super) fn draw(&self, rng: &mut crate::rng::Rng) -> GeneratorConfig {
        let pick = |rng: &mut crate::rng::Rng, n: usize| if n > 1 { rng.below(n) } else { 0 };
        let between = |rng: &mut crate::rng::Rng, (a, b): (usize, usize)| if a < b { rng.between(a, b) } else { a };
        let uniform = |rng: &mut crate::rng::Rng, (a, b): (f64, f64)| if a < b { rng.uniform(a, b) } else { a };
        let structure = self.structures[pick(rng, self.structures.len())];
        let tasks = between(rng, self.tasks);
        let uavs = between(rng, self.uavs);
        let range = uniform(rng, self.range);
        let mut config = GeneratorConfig::new(structure, tasks, uavs, range);
        config.layout = self.layouts[pick(rng, self.layouts.len())];
        config.base = self.bases[pick(rng, self.bases.len())];
        config.anchor_probability = uniform(rng, self.deps);
        config.rings = between(rng, self.depth) + 1;
        config
    }

    /// The configurations the spec can draw at its two ends (every field at its lowest, then
    /// at its highest), for each structure, layout and base: the generator checks each
    /// field on its own, so these stand for every draw.
    pub(super) fn ends(&self) -> Vec<GeneratorConfig> {
        let mut ends = Vec::new();
        for &structure in &self.structures {
            for &layout in &self.layouts {
                for &base in &self.bases {
                    for high in [false, true] {
                        let end = |(a, b): (usize, usize)| if high { b } else { a };
                        let range = if high { self.range.1 } else { self.range.0 };
                        let mut config = GeneratorConfig::new(structure, end(self.tasks), end(self.uavs), range);
                        config.layout = layout;
                        config.base = base;
                        config.anchor_probability = if high { self.deps.1 } else { self.deps.0 };
                        config.rings = end(self.depth) + 1;
                        ends.push(config);
                    }
                }
            }
        }
        ends
    }
}

/// The validation set: fixed by the seed, drawn from the data mix like the training data.
pub fn validation_set(config: &TrainConfig) -> Result<Vec<Instance>, TrainError> {
    let generators = config.generators()?;
    let seed = derive_seed(config.seed, u64::MAX);
    (0..config.validation_instances)
        .map(|i| {
            // Each instance draws its own configuration from its spec (a spec of single
            // values draws nothing).
            let mut draw = crate::rng::Rng::seed_from(derive_seed(seed, !(i as u64)));
            let generator = generators[i % generators.len()].draw(&mut draw);
            generate(&generator, seed, i as u64).map_err(|e| TrainError::Config(e.to_string()))
        })
        .collect()
}

/// The instances of batch `batch` of epoch `epoch`.
pub fn training_batch(config: &TrainConfig, epoch: usize, batch: usize) -> Result<Vec<Instance>, TrainError> {
    let generators = config.generators()?;
    let total: f64 = generators.iter().map(|g| g.weight).sum();
    let stream = derive_seed(config.seed, (epoch as u64) << 32 | batch as u64);
    let mut draw = crate::rng::Rng::seed_from(stream);
    let mut target = draw.next_f64() * total;
    let mut chosen = &generators[0];
    for sampler in &generators {
        chosen = sampler;
        if target < sampler.weight {
            break;
        }
        target -= sampler.weight;
    }
    // The batch's own configuration, drawn after the spec (no draw for single values).
    let chosen = chosen.draw(&mut draw);
    let start = batch * config.batch_size;
    let size = config.batch_size.min(config.instances_per_epoch.saturating_sub(start));
    (0..size).map(|i| generate(&chosen, stream, i as u64).map_err(|e| TrainError::Config(e.to_string()))).collect()
}

/// The batches BatchNorm is calibrated on
/// ([`calibrate_batch_norm`](crate::model::calibrate::calibrate_batch_norm)): `count` batches of
/// `batch_size` instances drawn from the data mix as training batches are, from a stream
/// of their own (fixed by the seed, apart from every epoch's).
pub fn calibration_batches(config: &TrainConfig, count: usize) -> Result<Vec<Vec<Instance>>, TrainError> {
    // An epoch no run reaches, with room for every batch: its instances are every batch's
    // full `batch_size`.
    let calibration = TrainConfig { instances_per_epoch: config.batch_size * count, ..config.clone() };
    (0..count).map(|b| training_batch(&calibration, u32::MAX as usize, b)).collect()
}
