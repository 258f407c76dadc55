//! The scenario generator of section V.A of the paper, rebuilt from its description.
//!
//! # Layout
//! Tasks are placed uniformly (by area) in a central disk of radius
//! [`GeneratorConfig::task_radius`] around the centre of the unit square, keeping at least
//! [`GeneratorConfig::min_distance`] between any two tasks. The disk is cut into
//! [`GeneratorConfig::rings`] concentric rings of equal area (so each ring holds about the
//! same number of tasks) and [`GeneratorConfig::sectors`] equal angular sectors; a
//! *region* is one (ring, sector) cell. The base is placed uniformly in the annulus
//! between [`GeneratorConfig::base_inner_radius`] and [`GeneratorConfig::base_outer_radius`]
//! around the centre, which does not overlap the task disk and stays inside the square.
//!
//! # Dependencies
//! Dependencies only join tasks in *adjacent regions*: the dependent lies one ring
//! further out than its prerequisite, in the same sector or a neighbouring one (sectors
//! wrap around). Because every dependency points one ring outwards, the graph is always
//! a DAG and its longest path has at most `rings - 1` hops (3 with the default 4 rings).
//! Adjacent regions are wide in the outer rings, so a pattern picks its partners at random
//! among the nearest candidates (twice as many as it needs), which keeps dependencies local.
//! Tasks are visited ring by ring, inner first (in random order within a ring); a task
//! becomes an *anchor* with probability [`GeneratorConfig::anchor_probability`], and the
//! structure decides what grows from an anchor:
//!
//! - **Long-Chain**: a chain through successive rings. From the anchor, repeatedly link
//!   to a task in the next ring that takes part in no dependency yet, until the outer
//!   ring or no candidate is left. Every task is on at most one chain.
//! - **Divergent**: one prerequisite feeding several dependents. The anchor links to
//!   2..=[`GeneratorConfig::max_fan`] tasks in the next ring that have no prerequisite
//!   yet. A task that already has a prerequisite always fans out in turn, which builds
//!   out-trees up to 3 hops deep.
//! - **Convergent**: several prerequisites feeding one dependent. Rings are visited outer
//!   first; the anchor takes 2..=`max_fan` prerequisites from the previous ring among tasks
//!   that feed nothing yet. A task that already feeds a dependent always gathers
//!   prerequisites in turn, which builds in-trees up to 3 hops deep.
//! - **Mixed**: every anchor picks one of a single link, a fan-out or a fan-in at random,
//!   so all three patterns appear in one graph and combine.
//!
//! All rewards are 1.0. The generator is deterministic for a seed on every platform: it
//! draws from the portable [`Rng`] and takes sines and cosines from `libm`, whose results
//! do not depend on the target.

use glam::DVec2;

use crate::instance::{Instance, Task, Uav};
use crate::rng::{derive_seed, Rng};

crate::names::named! {
    /// The four dependency structures of the paper's Fig. 3, in the paper's table order.
    pub enum Structure as "structure" {
        Mixed = "mixed",
        Divergent = "divergent",
        Convergent = "convergent",
        LongChain = "long-chain",
    }
}

crate::names::named! {
    /// Where the tasks lie. The paper's is [`Layout::Disk`]; the others place the same
    /// number of tasks elsewhere, for measuring how a model trained on the disk holds up.
    /// Whatever the layout, rings and sectors are taken around the centre of the square over
    /// the layout's extent, so the dependency patterns are built the same way.
    #[derive(Default)]
    pub enum Layout as "task layout" {
        /// Uniform by area in the central disk of radius [`GeneratorConfig::task_radius`].
        #[default]
        Disk = "disk",
        /// Uniform in the whole unit square.
        Square = "square",
        /// Around four centres drawn in `[0.15, 0.85]^2`, each task uniform in a disk of
        /// radius 0.1 around one of them.
        Clusters = "clusters",
        /// Uniform by area in the annulus of radii 0.3 and 0.4 around the centre.
        Ring = "ring",
    }
}

crate::names::named! {
    /// Where the base lies. The paper's is [`BasePlacement::Annulus`], outside the task disk.
    #[derive(Default)]
    pub enum BasePlacement as "base placement" {
        /// Uniform by area in the annulus between [`GeneratorConfig::base_inner_radius`] and
        /// [`GeneratorConfig::base_outer_radius`] around the centre.
        #[default]
        Annulus = "annulus",
        /// Uniform in the unit square, so possibly among the tasks.
        Anywhere = "anywhere",
        /// At the centre of the square, in the middle of the tasks.
        Centre = "centre",
    }
}

/// Everything that shapes a generated instance. Defaults are the values we use for the
/// paper's settings; every field may be changed.
#[derive(Debug, Clone, PartialEq)]
pub struct GeneratorConfig {
    /// Number of tasks `m`.
    pub tasks: usize,
    /// Number of UAVs `n`.
    pub uavs: usize,
    /// Flight range of every UAV. Default 1.8 (the paper's scale tests).
    pub range: f64,
    /// Dependency structure. Default Mixed.
    pub structure: Structure,
    /// Radius of the central task disk around (0.5, 0.5). Default 0.4.
    pub task_radius: f64,
    /// Number of equal-area concentric rings of the task disk. Default 4, which caps
    /// dependency chains at 3 hops.
    pub rings: usize,
    /// Number of equal angular sectors. Default 8.
    pub sectors: usize,
    /// Minimum distance between two tasks. Default 0.02. When the disk is too crowded for
    /// it (above about 600 tasks) the generator lowers it to `0.6 * sqrt(area / tasks)`,
    /// and if placement still fails it keeps shrinking it by 10% until every task fits.
    pub min_distance: f64,
    /// Inner radius of the base annulus. Default 0.44; it must exceed `task_radius`.
    pub base_inner_radius: f64,
    /// Outer radius of the base annulus. Default 0.5, so the base stays in the square.
    pub base_outer_radius: f64,
    /// Probability that a task becomes an anchor of a dependency pattern. Default 0.6.
    pub anchor_probability: f64,
    /// Largest number of dependents of a fan-out or prerequisites of a fan-in. Default 3.
    pub max_fan: usize,
    /// Where the tasks lie. Default [`Layout::Disk`], the paper's.
    pub layout: Layout,
    /// Where the base lies. Default [`BasePlacement::Annulus`], the paper's.
    pub base: BasePlacement,
}

impl GeneratorConfig {
    /// A configuration with the given size and structure and default layout parameters.
    pub fn new(structure: Structure, tasks: usize, uavs: usize, range: f64) -> Self {
        Self {
            tasks,
            uavs,
            range,
            structure,
            task_radius: 0.4,
            rings: 4,
            sectors: 8,
            min_distance: 0.02,
            base_inner_radius: 0.44,
            base_outer_radius: 0.5,
            anchor_probability: 0.6,
            max_fan: 3,
            layout: Layout::Disk,
            base: BasePlacement::Annulus,
        }
    }

    /// What sets this configuration apart from the paper's layout, for instance names:
    /// empty for the paper's, else `-square`, `-base-anywhere` and the like.
    pub fn variation_label(&self) -> String {
        let mut label = String::new();
        if self.layout != Layout::Disk {
            label += &format!("-{}", self.layout.name());
        }
        if self.base != BasePlacement::Annulus {
            label += &format!("-base-{}", self.base.name());
        }
        label
    }

    /// The short size label, for instance `T100U4`.
    pub fn size_label(&self) -> String {
        format!("T{}U{}", self.tasks, self.uavs)
    }

    /// Whether the generator accepts this configuration: what [`generate`] refuses, it
    /// refuses here, without generating anything.
    pub fn check(&self) -> Result<(), GeneratorError> {
        let bad = |what: &str| Err(GeneratorError::BadParameter(what.to_string()));
        if self.tasks == 0 {
            return bad("tasks must be at least 1");
        }
        if self.uavs == 0 {
            return bad("uavs must be at least 1");
        }
        if !(self.range.is_finite() && self.range > 0.0) {
            return bad("range must be finite and positive");
        }
        if !(self.task_radius > 0.0 && self.task_radius <= 0.5) {
            return bad("task_radius must lie in (0, 0.5]");
        }
        if self.rings == 0 || self.sectors == 0 {
            return bad("rings and sectors must be at least 1");
        }
        if !(self.min_distance.is_finite() && self.min_distance >= 0.0) {
            return bad("min_distance must be finite and not negative");
        }
        if self.base == BasePlacement::Annulus {
            if !(self.base_inner_radius <= self.base_outer_radius && self.base_outer_radius <= 0.5) {
                return bad("the base annulus needs base_inner_radius <= base_outer_radius <= 0.5");
            }
            if self.layout == Layout::Disk && self.base_inner_radius <= self.task_radius {
                return bad("the base annulus must lie outside the task disk: task_radius < base_inner_radius");
            }
        }
        if !(0.0..=1.0).contains(&self.anchor_probability) {
            return bad("anchor_probability must lie in [0, 1]");
        }
        if self.max_fan < 2 {
            return bad("max_fan must be at least 2");
        }
        Ok(())
    }
}

/// A named setting from the paper's experiments.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Preset {
    pub name: &'static str,
    pub structure: Structure,
    pub tasks: usize,
    pub uavs: usize,
    pub range: f64,
}

/// The scale tests (Mixed, range 1.8) and the structure tests (T120U4, range 2.0), plus
/// two small sizes for quick experiments.
pub const PRESETS: &[Preset] = &[
    Preset { name: "T20U2", structure: Structure::Mixed, tasks: 20, uavs: 2, range: 1.8 },
    Preset { name: "T50U3", structure: Structure::Mixed, tasks: 50, uavs: 3, range: 1.8 },
    Preset { name: "T80U4", structure: Structure::Mixed, tasks: 80, uavs: 4, range: 1.8 },
    Preset { name: "T80U6", structure: Structure::Mixed, tasks: 80, uavs: 6, range: 1.8 },
    Preset { name: "T100U4", structure: Structure::Mixed, tasks: 100, uavs: 4, range: 1.8 },
    Preset { name: "T100U6", structure: Structure::Mixed, tasks: 100, uavs: 6, range: 1.8 },
    Preset { name: "T150U4", structure: Structure::Mixed, tasks: 150, uavs: 4, range: 1.8 },
    Preset { name: "T150U6", structure: Structure::Mixed, tasks: 150, uavs: 6, range: 1.8 },
    Preset { name: "T200U4", structure: Structure::Mixed, tasks: 200, uavs: 4, range: 1.8 },
    Preset { name: "T200U6", structure: Structure::Mixed, tasks: 200, uavs: 6, range: 1.8 },
    Preset { name: "T120U4-mixed", structure: Structure::Mixed, tasks: 120, uavs: 4, range: 2.0 },
    Preset { name: "T120U4-divergent", structure: Structure::Divergent, tasks: 120, uavs: 4, range: 2.0 },
    Preset { name: "T120U4-convergent", structure: Structure::Convergent, tasks: 120, uavs: 4, range: 2.0 },
    Preset { name: "T120U4-long-chain", structure: Structure::LongChain, tasks: 120, uavs: 4, range: 2.0 },
];

impl Preset {
    /// Looks a preset up by name (case-insensitive).
    pub fn find(name: &str) -> Result<&'static Preset, GeneratorError> {
        PRESETS
            .iter()
            .find(|p| p.name.eq_ignore_ascii_case(name))
            .ok_or_else(|| GeneratorError::UnknownPreset(name.to_string()))
    }

    /// The generator configuration of this preset.
    pub fn config(&self) -> GeneratorConfig {
        GeneratorConfig::new(self.structure, self.tasks, self.uavs, self.range)
    }
}

/// Why the generator refused a request.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum GeneratorError {
    #[error(transparent)]
    UnknownName(#[from] crate::names::UnknownName),
    #[error("unknown preset {0:?}: see `c2t presets` for the list")]
    UnknownPreset(String),
    #[error("bad generator parameter: {0}")]
    BadParameter(String),
}

/// Generates instance number `index` of the batch seeded by `seed`. Each index has a
/// stream of its own, so instance 7 is the same whether 8 or 800 are generated.
pub fn generate(config: &GeneratorConfig, seed: u64, index: u64) -> Result<Instance, GeneratorError> {
    config.check()?;
    let mut rng = Rng::seed_from(derive_seed(seed, index));
    let placed = place_tasks(config, &mut rng);
    let base = place_base(config, &mut rng);
    let dependencies = build_dependencies(config, &placed, &mut rng);
    let tasks = placed.iter().map(|p| Task { pos: p.pos, reward: 1.0 }).collect();
    let uavs = vec![Uav { range: config.range }; config.uavs];
    let name = format!("{}-{}{}-{seed}-{index}", config.size_label(), config.structure, config.variation_label());
    Instance::new(name, base, tasks, dependencies, uavs)
        .map_err(|e| GeneratorError::BadParameter(format!("generated an invalid instance ({e}); this is a bug")))
}

/// A placed task and the region it lies in.
#[derive(Debug, Clone, Copy)]
struct Placed {
    pos: DVec2,
    ring: usize,
    sector: usize,
}

const CENTRE: DVec2 = DVec2::new(0.5, 0.5);

fn polar(radius: f64, angle: f64) -> DVec2 {
    polar_around(CENTRE, radius, angle)
}

fn polar_around(centre: DVec2, radius: f64, angle: f64) -> DVec2 {
    centre + DVec2::new(radius * libm::cos(angle), radius * libm::sin(angle))
}

/// The cluster centres of [`Layout::Clusters`].
const CLUSTERS: usize = 4;
/// The radius of each cluster of [`Layout::Clusters`].
const CLUSTER_RADIUS: f64 = 0.1;
/// The inner and outer radii of [`Layout::Ring`].
const RING_RADII: (f64, f64) = (0.3, 0.4);

/// The area tasks are spread over, which sets the crowding distance.
fn layout_area(config: &GeneratorConfig) -> f64 {
    use std::f64::consts::PI;
    match config.layout {
        Layout::Disk => PI * config.task_radius * config.task_radius,
        Layout::Square => 1.0,
        Layout::Clusters => CLUSTERS as f64 * PI * CLUSTER_RADIUS * CLUSTER_RADIUS,
        Layout::Ring => PI * (RING_RADII.1 * RING_RADII.1 - RING_RADII.0 * RING_RADII.0),
    }
}

/// A candidate task position, and its share of the layout's squared radius around the
/// centre (which ring it is in) and its turn (which sector).
fn candidate(config: &GeneratorConfig, centres: &[DVec2], rng: &mut Rng) -> (DVec2, f64, f64) {
    let around_centre = |pos: DVec2, largest_squared: f64| {
        let offset = pos - CENTRE;
        let turn = libm::atan2(offset.y, offset.x).rem_euclid(std::f64::consts::TAU) / std::f64::consts::TAU;
        (pos, (offset.length_squared() / largest_squared).min(1.0), turn.min(1.0 - f64::EPSILON))
    };
    match config.layout {
        Layout::Disk => {
            // Area-uniform sampling: the squared radius is uniform.
            let share = rng.next_f64();
            let turn = rng.next_f64();
            let radius = config.task_radius * share.sqrt();
            (polar(radius, std::f64::consts::TAU * turn), share, turn)
        }
        Layout::Square => {
            let pos = DVec2::new(rng.next_f64(), rng.next_f64());
            around_centre(pos, 0.5)
        }
        Layout::Clusters => {
            let centre = centres[rng.below(centres.len())];
            let radius = CLUSTER_RADIUS * rng.next_f64().sqrt();
            let angle = rng.uniform(0.0, std::f64::consts::TAU);
            let pos = polar_around(centre, radius, angle).clamp(DVec2::ZERO, DVec2::ONE);
            around_centre(pos, 0.5)
        }
        Layout::Ring => {
            let (inner, outer) = (RING_RADII.0 * RING_RADII.0, RING_RADII.1 * RING_RADII.1);
            let squared = rng.uniform(inner, outer);
            let turn = rng.next_f64();
            let pos = polar(squared.sqrt(), std::f64::consts::TAU * turn);
            (pos, (squared - inner) / (outer - inner), turn)
        }
    }
}

fn place_tasks(config: &GeneratorConfig, rng: &mut Rng) -> Vec<Placed> {
    let area = layout_area(config);
    let mut min_distance = config.min_distance.min(0.6 * (area / config.tasks as f64).sqrt());
    let centres: Vec<DVec2> = match config.layout {
        Layout::Clusters => {
            (0..CLUSTERS).map(|_| DVec2::new(rng.uniform(0.15, 0.85), rng.uniform(0.15, 0.85))).collect()
        }
        _ => Vec::new(),
    };
    let mut placed: Vec<Placed> = Vec::with_capacity(config.tasks);
    let mut failures = 0;
    while placed.len() < config.tasks {
        let (pos, share, turn) = candidate(config, &centres, rng);
        let crowded = placed.iter().any(|p| p.pos.distance_squared(pos) < min_distance * min_distance);
        if crowded {
            failures += 1;
            if failures > 200 {
                min_distance *= 0.9;
                failures = 0;
            }
            continue;
        }
        failures = 0;
        // Equal-area rings: ring k holds squared radii in [k/K, (k+1)/K) of the layout's.
        let ring = ((share * config.rings as f64) as usize).min(config.rings - 1);
        let sector = ((turn * config.sectors as f64) as usize).min(config.sectors - 1);
        placed.push(Placed { pos: pos.clamp(DVec2::ZERO, DVec2::ONE), ring, sector });
    }
    placed
}

fn place_base(config: &GeneratorConfig, rng: &mut Rng) -> DVec2 {
    match config.base {
        BasePlacement::Annulus => {}
        BasePlacement::Anywhere => return DVec2::new(rng.next_f64(), rng.next_f64()),
        BasePlacement::Centre => return CENTRE,
    }
    let inner = config.base_inner_radius * config.base_inner_radius;
    let outer = config.base_outer_radius * config.base_outer_radius;
    let radius = rng.uniform(inner, outer).sqrt();
    let angle = rng.uniform(0.0, std::f64::consts::TAU);
    polar(radius, angle).clamp(DVec2::ZERO, DVec2::ONE)
}

/// The dependency graph under construction, with the degree bookkeeping the patterns use.
struct Graph {
    edges: Vec<(usize, usize)>,
    in_degree: Vec<usize>,
    out_degree: Vec<usize>,
}

impl Graph {
    fn link(&mut self, prerequisite: usize, dependent: usize) {
        // Both are 0-based task indices here; ids are 1-based in the instance.
        if !self.edges.contains(&(prerequisite + 1, dependent + 1)) {
            self.edges.push((prerequisite + 1, dependent + 1));
            self.in_degree[dependent] += 1;
            self.out_degree[prerequisite] += 1;
        }
    }

    fn untouched(&self, task: usize) -> bool {
        self.in_degree[task] == 0 && self.out_degree[task] == 0
    }
}

/// Tasks grouped by region, and the adjacency between regions.
struct Regions<'a> {
    config: &'a GeneratorConfig,
    placed: &'a [Placed],
    /// `members[ring][sector]` lists the tasks of that region in placement order.
    members: Vec<Vec<Vec<usize>>>,
}

impl<'a> Regions<'a> {
    fn new(config: &'a GeneratorConfig, placed: &'a [Placed]) -> Self {
        let mut members = vec![vec![Vec::new(); config.sectors]; config.rings];
        for (task, p) in placed.iter().enumerate() {
            members[p.ring][p.sector].push(task);
        }
        Self { config, placed, members }
    }

    /// Tasks of `ring` in the sector `sector` or next to it.
    fn near(&self, ring: usize, sector: usize) -> Vec<usize> {
        let s = self.config.sectors;
        let mut sectors = vec![sector, (sector + 1) % s, (sector + s - 1) % s];
        sectors.sort_unstable();
        sectors.dedup();
        sectors.iter().flat_map(|&k| self.members[ring][k].iter().copied()).collect()
    }

    /// Tasks in regions adjacent to `task`, one ring further out.
    fn outward(&self, task: usize) -> Vec<usize> {
        let p = self.placed[task];
        if p.ring + 1 >= self.config.rings {
            Vec::new()
        } else {
            self.near(p.ring + 1, p.sector)
        }
    }

    /// Tasks in regions adjacent to `task`, one ring further in.
    fn inward(&self, task: usize) -> Vec<usize> {
        let p = self.placed[task];
        if p.ring == 0 {
            Vec::new()
        } else {
            self.near(p.ring - 1, p.sector)
        }
    }

    /// All tasks, ring by ring from the inside, shuffled within each ring.
    fn inner_first(&self, rng: &mut Rng) -> Vec<usize> {
        let mut order = Vec::with_capacity(self.placed.len());
        for ring in &self.members {
            let mut tasks: Vec<usize> = ring.iter().flatten().copied().collect();
            tasks.sort_unstable();
            rng.shuffle(&mut tasks);
            order.extend(tasks);
        }
        order
    }
}

/// Picks up to `count` distinct tasks among `candidates` that satisfy `keep`, at random
/// among the `2 * count` nearest to `from`, so that dependencies stay local within the
/// (wide) adjacent regions.
fn pick(
    rng: &mut Rng,
    placed: &[Placed],
    from: usize,
    mut candidates: Vec<usize>,
    count: usize,
    keep: impl Fn(usize) -> bool,
) -> Vec<usize> {
    candidates.retain(|&c| keep(c));
    let origin = placed[from].pos;
    candidates.sort_by(|&a, &b| {
        origin.distance_squared(placed[a].pos).total_cmp(&origin.distance_squared(placed[b].pos)).then(a.cmp(&b))
    });
    candidates.truncate(2 * count);
    rng.shuffle(&mut candidates);
    candidates.truncate(count);
    candidates
}

fn build_dependencies(config: &GeneratorConfig, placed: &[Placed], rng: &mut Rng) -> Vec<(usize, usize)> {
    let regions = Regions::new(config, placed);
    let m = placed.len();
    let mut graph = Graph { edges: Vec::new(), in_degree: vec![0; m], out_degree: vec![0; m] };
    let p = config.anchor_probability;
    match config.structure {
        Structure::LongChain => {
            for anchor in regions.inner_first(rng) {
                if !graph.untouched(anchor) || !rng.chance(p) {
                    continue;
                }
                let mut current = anchor;
                loop {
                    let next = pick(rng, placed, current, regions.outward(current), 1, |c| graph.untouched(c));
                    let Some(&next) = next.first() else { break };
                    graph.link(current, next);
                    current = next;
                }
            }
        }
        Structure::Divergent => {
            for anchor in regions.inner_first(rng) {
                if graph.out_degree[anchor] > 0 || !(graph.in_degree[anchor] > 0 || rng.chance(p)) {
                    continue;
                }
                let fan = rng.between(2, config.max_fan);
                for dependent in pick(rng, placed, anchor, regions.outward(anchor), fan, |c| graph.untouched(c)) {
                    graph.link(anchor, dependent);
                }
            }
        }
        Structure::Convergent => {
            let mut order = regions.inner_first(rng);
            order.reverse();
            for anchor in order {
                if graph.in_degree[anchor] > 0 || !(graph.out_degree[anchor] > 0 || rng.chance(p)) {
                    continue;
                }
                let fan = rng.between(2, config.max_fan);
                for prerequisite in pick(rng, placed, anchor, regions.inward(anchor), fan, |c| graph.untouched(c)) {
                    graph.link(prerequisite, anchor);
                }
            }
        }
        Structure::Mixed => {
            for anchor in regions.inner_first(rng) {
                if !rng.chance(p) {
                    continue;
                }
                match rng.below(3) {
                    0 => {
                        for dependent in
                            pick(rng, placed, anchor, regions.outward(anchor), 1, |c| graph.in_degree[c] == 0)
                        {
                            graph.link(anchor, dependent);
                        }
                    }
                    1 => {
                        let fan = rng.between(2, config.max_fan);
                        for dependent in
                            pick(rng, placed, anchor, regions.outward(anchor), fan, |c| graph.in_degree[c] == 0)
                        {
                            graph.link(anchor, dependent);
                        }
                    }
                    _ => {
                        let Some(&dependent) =
                            pick(rng, placed, anchor, regions.outward(anchor), 1, |c| graph.in_degree[c] == 0).first()
                        else {
                            continue;
                        };
                        let others = rng.between(1, config.max_fan - 1);
                        let mut prerequisites = vec![anchor];
                        prerequisites.extend(pick(rng, placed, dependent, regions.inward(dependent), others, |c| {
                            c != anchor && graph.out_degree[c] == 0
                        }));
                        for prerequisite in prerequisites {
                            graph.link(prerequisite, dependent);
                        }
                    }
                }
            }
        }
    }
    graph.edges
}

/// Summary statistics of a dependency graph, reported by `c2t generate` and in the docs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DependencyStats {
    /// Number of dependencies.
    pub dependencies: usize,
    /// Fraction of tasks that are a prerequisite or a dependent of some task.
    pub involved_fraction: f64,
    /// Number of hops of the longest dependency path.
    pub longest_path: usize,
    /// Largest number of direct prerequisites of one task.
    pub max_in_degree: usize,
    /// Largest number of direct dependents of one task.
    pub max_out_degree: usize,
}

impl DependencyStats {
    /// Measures an instance's dependency graph.
    pub fn of(instance: &Instance) -> Self {
        let m = instance.num_tasks();
        let mut depth = vec![0usize; m + 1];
        // Dependencies are acyclic, so repeated relaxation in topological order settles.
        let order = crate::causal::topological_order(instance);
        for &node in &order {
            for &next in instance.successors(node) {
                depth[next] = depth[next].max(depth[node] + 1);
            }
        }
        let involved =
            (1..=m).filter(|&t| !instance.prerequisites(t).is_empty() || !instance.successors(t).is_empty()).count();
        Self {
            dependencies: instance.dependencies().len(),
            involved_fraction: if m == 0 { 0.0 } else { involved as f64 / m as f64 },
            longest_path: depth.iter().copied().max().unwrap_or(0),
            max_in_degree: (1..=m).map(|t| instance.prerequisites(t).len()).max().unwrap_or(0),
            max_out_degree: (1..=m).map(|t| instance.successors(t).len()).max().unwrap_or(0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_generates_a_valid_instance_of_its_size() {
        for preset in PRESETS {
            let instance = generate(&preset.config(), 126, 0).unwrap();
            assert_eq!(instance.num_tasks(), preset.tasks);
            assert_eq!(instance.num_uavs(), preset.uavs);
            assert!(instance.uavs().iter().all(|u| u.range == preset.range));
            assert!(instance.tasks().iter().all(|t| t.reward == 1.0));
        }
    }

    #[test]
    fn the_same_seed_and_index_give_the_same_instance() {
        let config = Preset::find("T100U4").unwrap().config();
        assert_eq!(generate(&config, 5, 3).unwrap(), generate(&config, 5, 3).unwrap());
        assert_ne!(generate(&config, 5, 3).unwrap(), generate(&config, 5, 4).unwrap());
    }

    #[test]
    fn tasks_keep_their_distance_and_the_base_stays_outside_the_task_disk() {
        for structure in Structure::ALL {
            let config = GeneratorConfig::new(structure, 200, 6, 1.8);
            let instance = generate(&config, 1, 0).unwrap();
            let tasks = instance.tasks();
            for (i, a) in tasks.iter().enumerate() {
                assert!(a.pos.distance(CENTRE) <= config.task_radius + 1e-12);
                for b in &tasks[i + 1..] {
                    assert!(a.pos.distance(b.pos) >= config.min_distance - 1e-12);
                }
            }
            let base_radius = instance.base().distance(CENTRE);
            assert!(base_radius >= config.base_inner_radius - 1e-12 && base_radius <= config.base_outer_radius + 1e-12);
        }
    }

    #[test]
    fn each_structure_has_its_shape() {
        let stats = |structure| {
            let config = GeneratorConfig::new(structure, 120, 4, 2.0);
            DependencyStats::of(&generate(&config, 126, 0).unwrap())
        };
        let chain = stats(Structure::LongChain);
        assert!(chain.max_in_degree <= 1 && chain.max_out_degree <= 1, "{chain:?}");
        assert_eq!(chain.longest_path, 3, "{chain:?}");
        let divergent = stats(Structure::Divergent);
        assert_eq!(divergent.max_in_degree, 1, "{divergent:?}");
        assert!(divergent.max_out_degree >= 2, "{divergent:?}");
        let convergent = stats(Structure::Convergent);
        assert_eq!(convergent.max_out_degree, 1, "{convergent:?}");
        assert!(convergent.max_in_degree >= 2, "{convergent:?}");
        let mixed = stats(Structure::Mixed);
        assert!(mixed.max_in_degree >= 2 && mixed.max_out_degree >= 2, "{mixed:?}");
        for s in [chain, divergent, convergent, mixed] {
            assert!(s.longest_path <= 3, "{s:?}");
            assert!(s.involved_fraction > 0.3, "{s:?}");
        }
    }

    #[test]
    fn crowded_disks_still_place_every_task() {
        let config = GeneratorConfig::new(Structure::Mixed, 2000, 2, 1.0);
        assert_eq!(generate(&config, 0, 0).unwrap().num_tasks(), 2000);
    }

    #[test]
    fn bad_parameters_are_named() {
        let mut config = GeneratorConfig::new(Structure::Mixed, 10, 2, 1.0);
        config.base_inner_radius = 0.3;
        let err = generate(&config, 0, 0).unwrap_err();
        assert!(err.to_string().contains("base annulus"), "{err}");
        assert!(Structure::parse("spiral").is_err());
        assert_eq!(Structure::parse("Long-Chain").unwrap(), Structure::LongChain);
        assert!(Preset::find("t100u4").is_ok());
        assert!(Layout::parse("spiral")
            .unwrap_err()
            .to_string()
            .contains("expected one of disk, square, clusters, ring"));
        assert_eq!(BasePlacement::parse("centre").unwrap(), BasePlacement::Centre);
    }

    /// Each layout puts its tasks where it says, every structure still builds its patterns
    /// there, and each base placement puts the base where it says.
    #[test]
    fn layouts_and_base_placements_put_things_where_they_say() {
        for layout in Layout::ALL.iter().copied() {
            for structure in Structure::ALL {
                let mut config = GeneratorConfig::new(structure, 150, 4, 1.8);
                config.layout = layout;
                let instance = generate(&config, 3, 1).unwrap();
                assert_eq!(instance.num_tasks(), 150);
                for task in instance.tasks() {
                    let r = task.pos.distance(CENTRE);
                    let inside = match layout {
                        Layout::Disk => r <= config.task_radius + 1e-12,
                        Layout::Square => (0.0..=1.0).contains(&task.pos.x) && (0.0..=1.0).contains(&task.pos.y),
                        Layout::Clusters => (0.0..=1.0).contains(&task.pos.x) && (0.0..=1.0).contains(&task.pos.y),
                        Layout::Ring => (RING_RADII.0 - 1e-12..=RING_RADII.1 + 1e-12).contains(&r),
                    };
                    assert!(inside, "{layout:?}: a task at {}", task.pos);
                }
                let stats = DependencyStats::of(&instance);
                assert!(stats.involved_fraction > 0.2, "{layout:?} {structure:?}: {stats:?}");
            }
        }
        // Of a 10 × 10 grid over the square, 200 uniform tasks fill most cells, and four
        // clusters of radius 0.1 (each within 3 × 3 cells) at most 36.
        let cells = |layout: Layout| {
            let mut config = GeneratorConfig::new(Structure::Mixed, 200, 4, 1.8);
            config.layout = layout;
            let instance = generate(&config, 9, 0).unwrap();
            let mut cells: Vec<(usize, usize)> = instance
                .tasks()
                .iter()
                .map(|t| (((t.pos.x * 10.0) as usize).min(9), ((t.pos.y * 10.0) as usize).min(9)))
                .collect();
            cells.sort_unstable();
            cells.dedup();
            cells.len()
        };
        assert!(cells(Layout::Clusters) <= 36, "{}", cells(Layout::Clusters));
        assert!(cells(Layout::Square) >= 70, "{}", cells(Layout::Square));
        for (base, check) in [
            (BasePlacement::Centre, Box::new(|p: DVec2| p == CENTRE) as Box<dyn Fn(DVec2) -> bool>),
            (BasePlacement::Anywhere, Box::new(|p: DVec2| (0.0..=1.0).contains(&p.x) && (0.0..=1.0).contains(&p.y))),
        ] {
            let mut config = GeneratorConfig::new(Structure::Mixed, 50, 3, 1.8);
            config.base = base;
            let bases: Vec<DVec2> = (0..20).map(|i| generate(&config, 4, i).unwrap().base()).collect();
            assert!(bases.iter().all(|&p| check(p)), "{base:?}: {bases:?}");
            assert!(generate(&config, 4, 0).unwrap().name().ends_with(&format!("-base-{}-4-0", base.name())));
        }
        let mut anywhere = GeneratorConfig::new(Structure::Mixed, 50, 3, 1.8);
        anywhere.base = BasePlacement::Anywhere;
        let inside = (0..50).filter(|&i| generate(&anywhere, 4, i).unwrap().base().distance(CENTRE) < 0.4).count();
        assert!(inside > 10, "a base anywhere lands among the tasks now and then: {inside} of 50");
    }

    /// The paper's layout draws exactly as before the other layouts existed: the same
    /// instance for the same seed (cli/tests/suite/properties.rs pins one).
    #[test]
    fn the_default_layout_is_the_papers() {
        let config = GeneratorConfig::new(Structure::Mixed, 20, 2, 1.8);
        assert_eq!((config.layout, config.base), (Layout::Disk, BasePlacement::Annulus));
        assert_eq!(config.variation_label(), "");
    }
}
