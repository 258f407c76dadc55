//! Side-by-side comparison of solvers in the paper's table layout (section V.B): per
//! instance family and method, ATCR mean ± 95% CI, mean time per instance, and the gap to
//! the best method, `(ATCR_best - ATCR) / ATCR_best`.
//!
//! This module names families and formats tables; running the solvers and keeping time is
//! the caller's.

use serde::Serialize;

use crate::generator::{GeneratorConfig, GeneratorError, Preset, Structure};
use crate::stats::Summary;

/// A family of instances: a generator configuration with a name.
#[derive(Debug, Clone, PartialEq)]
pub struct Family {
    pub name: String,
    pub config: GeneratorConfig,
}

impl Family {
    /// Parses a family name: a preset (`T100U4`, `T120U4-long-chain`, see `c2t presets`), or
    /// `T<m>U<n>[-<structure>][@<range>]`, where the structure defaults to mixed and the
    /// range to the paper's convention: 1.8 for mixed (the scale tests), 2.0 for the other
    /// structures (the structure tests). Either may be followed by `+key=value` changes to
    /// the generator: `layout=disk|square|clusters|ring`, `base=annulus|anywhere|centre`,
    /// `deps=P` (the probability that a task anchors a dependency pattern, 0 to 1; the
    /// paper's is 0.6) and `depth=H` (dependency chains of up to H hops; the paper's is 3).
    pub fn parse(text: &str) -> Result<Self, GeneratorError> {
        let mut parts = text.split('+');
        let head = parts.next().unwrap_or_default();
        let mut family = Self::parse_size(head)?;
        for change in parts {
            let bad = |why: &str| GeneratorError::BadParameter(format!("family {text:?}: {change:?}: {why}"));
            let (key, value) = change.split_once('=').ok_or_else(|| bad("expected key=value"))?;
            let config = &mut family.config;
            match key {
                "layout" => config.layout = crate::generator::Layout::parse(value)?,
                "base" => config.base = crate::generator::BasePlacement::parse(value)?,
                "deps" => {
                    config.anchor_probability = value
                        .parse::<f64>()
                        .ok()
                        .filter(|p| (0.0..=1.0).contains(p))
                        .ok_or_else(|| bad("deps must be a probability from 0 to 1"))?
                }
                "depth" => {
                    let hops = value
                        .parse::<usize>()
                        .ok()
                        .filter(|&h| (1..=20).contains(&h))
                        .ok_or_else(|| bad("depth must be 1 to 20 hops"))?;
                    config.rings = hops + 1;
                }
                _ => return Err(bad("unknown change: expected layout, base, deps or depth")),
            }
        }
        family.config.check()?;
        family.name = text.to_string();
        Ok(family)
    }

    /// A preset or `T<m>U<n>[-<structure>][@<range>]`, without changes.
    fn parse_size(text: &str) -> Result<Self, GeneratorError> {
        if let Ok(preset) = Preset::find(text) {
            return Ok(Self { name: preset.name.to_string(), config: preset.config() });
        }
        let bad = || {
            GeneratorError::BadParameter(format!(
                "family {text:?}: expected a preset or T<m>U<n>[-<structure>][@<range>]"
            ))
        };
        let (body, range) = match text.split_once('@') {
            Some((body, range)) => (body, Some(range.parse::<f64>().map_err(|_| bad())?)),
            None => (text, None),
        };
        let (size, structure) = match body.split_once('-') {
            Some((size, structure)) => (size, Structure::parse(structure)?),
            None => (body, Structure::Mixed),
        };
        let size = size.strip_prefix(['T', 't']).ok_or_else(bad)?;
        let (tasks, uavs) = size.split_once(['U', 'u']).ok_or_else(bad)?;
        let tasks = tasks.parse::<usize>().map_err(|_| bad())?;
        let uavs = uavs.parse::<usize>().map_err(|_| bad())?;
        let range = range.unwrap_or(if structure == Structure::Mixed { 1.8 } else { 2.0 });
        Ok(Self { name: text.to_string(), config: GeneratorConfig::new(structure, tasks, uavs, range) })
    }
}

crate::names::named! {
    /// The paper's three experiments (section V), each a set of families and methods, and
    /// ours.
    pub enum Suite as "suite" {
        /// Table I: T80U4 to T200U6, Mixed, range 1.8.
        Scale = "scale",
        /// Table II: T120U4, range 2.0, the four structures, with the ablations.
        Structures = "structures",
        /// Table III: T150U6 Mixed under perception radii from full information down to 0.2.
        Observability = "observability",
        /// Ours, not the paper's: families that differ from the training mix in what a user
        /// would change (the base, where the tasks lie, how many dependencies and how deep,
        /// sizes, team sizes, ranges, small hand-sized instances), with the greedy heuristic,
        /// the search and every model of the index. See [`ROBUSTNESS_FAMILIES`].
        Robustness = "robustness",
    }
}

/// The families of the robustness suite, fixed before any model was trained against
/// them (docs/RESULTS.md lists them with their reasons). The first is the training mix's
/// own Mixed T100U4, for reference.
pub const ROBUSTNESS_FAMILIES: &[&str] = &[
    "T100U4",
    "T100U4+base=anywhere",
    "T100U4+base=centre",
    "T100U4+layout=square",
    "T100U4+layout=clusters",
    "T100U4+layout=ring",
    "T100U4+deps=0",
    "T100U4+deps=1",
    "T100U4-long-chain+depth=7",
    "T20U2",
    "T300U8",
    "T100U2",
    "T100U8",
    "T100U4@1.2",
    "T100U4@3.0",
    "T12U2+layout=square+base=anywhere",
];

/// A model the suites name, by variant (`c2t-ja`, `am-joint`, `no-cga`, `no-pha`, `no-ce`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SuiteModel {
    pub variant: String,
    pub label: String,
    pub file: String,
}

/// One method of a suite: ready to run, or left out with the reason (a model that is not
/// shipped).
#[derive(Debug, Clone, PartialEq)]
pub enum SuiteMethod {
    Ready(Method),
    Missing { label: String, reason: String },
}

impl Suite {
    /// The families, as [`Family::parse`] names them.
    pub fn families(self) -> Vec<String> {
        let names: &[&str] = match self {
            Suite::Scale => &["T80U4", "T80U6", "T100U4", "T100U6", "T150U4", "T150U6", "T200U4", "T200U6"],
            Suite::Structures => &["T120U4-mixed", "T120U4-divergent", "T120U4-convergent", "T120U4-long-chain"],
            Suite::Observability => &["T150U6"],
            Suite::Robustness => ROBUSTNESS_FAMILIES,
        };
        names.iter().map(|n| n.to_string()).collect()
    }

    /// The methods, with `time` seconds for the search and the exact solver, and the models
    /// found by variant in `models` (a method whose model is missing is kept, marked).
    pub fn methods(self, models: &[SuiteModel], time: f64) -> Vec<SuiteMethod> {
        let with_model = |variant: &str, label: &str, change: &dyn Fn(&mut Method)| match models
            .iter()
            .find(|m| m.variant == variant)
        {
            Some(m) => {
                let mut method = Method::new(
                    label,
                    MethodKind::Model {
                        file: m.file.clone(),
                        samples: 0,
                        temperature: Default::default(),
                        symmetries: false,
                        beam: None,
                    },
                );
                change(&mut method);
                SuiteMethod::Ready(method)
            }
            None => SuiteMethod::Missing {
                label: label.to_string(),
                reason: format!("no {variant} model in the model index"),
            },
        };
        let timed = |label: String, kind: MethodKind| {
            SuiteMethod::Ready(Method { time_limit: Some(time), ..Method::new(&label, kind) })
        };
        let greedy = SuiteMethod::Ready(Method::new("greedy heuristic", MethodKind::Greedy));
        let search = |iterations| timed(format!("search {time} s"), MethodKind::Search { iterations });
        let plain = |_: &mut Method| {};
        match self {
            Suite::Scale | Suite::Structures => {
                let mut methods = vec![
                    timed(format!("exact {time} s"), MethodKind::Exact),
                    search(1_000_000_000),
                    greedy,
                    with_model("am-joint", "AM-joint", &plain),
                    with_model("c2t-ja", "C2T-JA", &plain),
                    with_model("c2t-ja", "C2T-JA best of 16 ×8", &|m| {
                        if let MethodKind::Model { samples, symmetries, .. } = &mut m.kind {
                            (*samples, *symmetries) = (16, true);
                        }
                    }),
                    with_model("c2t-ja", &format!("C2T-JA + search {time} s"), &|m| {
                        m.then_search = Some(ThenSearch::For(time))
                    }),
                ];
                if self == Suite::Structures {
                    methods.push(with_model("no-cga", "w/o CGA", &plain));
                    methods.push(with_model("no-pha", "w/o PHA", &plain));
                    methods.push(with_model("no-ce", "w/o CE", &plain));
                }
                methods
            }
            Suite::Robustness => vec![
                search(usize::MAX),
                greedy,
                with_model("c2t-ja", "C2T-JA", &plain),
                with_model("am-joint", "AM-joint", &plain),
                with_model("no-cga", "w/o CGA", &plain),
                with_model("no-pha", "w/o PHA", &plain),
                with_model("no-ce", "w/o CE", &plain),
            ],
            Suite::Observability => {
                let mut methods = vec![with_model("c2t-ja", "C2T-JA static", &plain)];
                for radius in [0.5, 0.4, 0.3, 0.2] {
                    methods
                        .push(with_model("c2t-ja", &format!("C2T-JA radius {radius}"), &|m| m.radius = Some(radius)));
                }
                methods
            }
        }
    }
}

/// How long the search that follows a model's plan runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ThenSearch {
    /// This many seconds after the model's plan.
    For(f64),
    /// Until the whole method has taken this many seconds, the model's decoding included
    /// (no search at all when the model took them).
    Until(f64),
}

impl ThenSearch {
    /// The search's seconds when the model's plan took `elapsed` seconds; none are left when
    /// this is zero or less.
    pub fn seconds_left(self, elapsed: f64) -> f64 {
        match self {
            ThenSearch::For(seconds) => seconds,
            ThenSearch::Until(budget) => budget - elapsed,
        }
    }
}

/// What a [`Method`] runs.
#[derive(Debug, Clone, PartialEq)]
pub enum MethodKind {
    /// The greedy heuristic.
    Greedy,
    /// The random policy, seeded per instance.
    Random,
    /// The search from the greedy plan, stopped after `iterations` or the method's time
    /// limit, whichever comes first.
    Search { iterations: usize },
    /// The exact solver, within the method's time limit.
    Exact,
    /// A model file, greedy, plus `samples` sampled episodes per view (drawn at
    /// `temperature`), a beam search per view and the 8 symmetries of the square if asked.
    Model {
        file: String,
        samples: usize,
        temperature: crate::temperature::Temperature,
        symmetries: bool,
        beam: Option<crate::beam::Beam>,
    },
}

/// One method of a benchmark: what runs, under which limits, with its label in the tables.
///
/// As text (`c2t bench --solver`), a method is `[LABEL=]KIND[,OPTION...]`: the kind is
/// `greedy`, `random`, `search`, `exact` or `model:FILE`; a model takes `samples=N`,
/// `temperature=T` (the samples' temperature, default 1), `beam=WIDTHxEXPANSION` (beam
/// search), `symmetries`, `radius=R` (partial observability),
/// and `then-search=SECONDS` (the search warm-started from the model's plan) or
/// `budget=SECONDS` (the same search, until model and search together have taken that
/// long); the search and the exact solver take
/// `time=SECONDS`, the search `iterations=N`. Without a label, the text is the label.
#[derive(Debug, Clone, PartialEq)]
pub struct Method {
    pub label: String,
    pub kind: MethodKind,
    /// The time limit of the search or the exact solver, in seconds.
    pub time_limit: Option<f64>,
    /// The perception radius the method plans under, if any.
    pub radius: Option<f64>,
    /// The search warm-started from a model's plan, if any.
    pub then_search: Option<ThenSearch>,
}

/// Why a method's text does not parse.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("method {text:?}: {why}")]
pub struct MethodError {
    pub text: String,
    pub why: String,
}

impl Method {
    /// A method of this kind with no limits.
    pub fn new(label: &str, kind: MethodKind) -> Self {
        Self { label: label.to_string(), kind, time_limit: None, radius: None, then_search: None }
    }

    /// The model file, for a model's method.
    pub fn model_file(&self) -> Option<&str> {
        match &self.kind {
            MethodKind::Model { file, .. } => Some(file),
            _ => None,
        }
    }
}

impl std::str::FromStr for Method {
    type Err = MethodError;

    fn from_str(text: &str) -> Result<Self, MethodError> {
        let fail = |why: String| MethodError { text: text.to_string(), why };
        let (label, rest) = match text.split_once('=') {
            Some((label, rest)) if !label.contains([':', ',']) => (label, rest),
            _ => (text, text),
        };
        let mut parts = rest.split(',');
        let head = parts.next().unwrap_or_default();
        let mut kind = match head.split_once(':') {
            Some(("model", file)) if !file.is_empty() => MethodKind::Model {
                file: file.to_string(),
                samples: 0,
                temperature: Default::default(),
                symmetries: false,
                beam: None,
            },
            _ => match crate::SolverName::parse(head).map_err(|e| {
                // A label with a comma or a colon is read as part of the method: say so when
                // what follows its `=` is a method.
                let labelled = text.split_once('=').is_some_and(|(_, rest)| {
                    let kind = rest.split(',').next().unwrap_or_default();
                    kind.starts_with("model:") || crate::SolverName::parse(kind).is_ok()
                });
                let hint = if labelled { " (a label may not contain ',' or ':')" } else { "" };
                fail(format!("{e}{hint}"))
            })? {
                crate::SolverName::Greedy => MethodKind::Greedy,
                crate::SolverName::Random => MethodKind::Random,
                crate::SolverName::Search => MethodKind::Search { iterations: 0 },
                crate::SolverName::Exact => MethodKind::Exact,
                crate::SolverName::Model => return Err(fail("write model:FILE".into())),
            },
        };
        let mut method = Method::new(label, MethodKind::Greedy);
        let mut iterations = None;
        let seconds = |key: &str, value: &str| {
            value
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite() && *x > 0.0)
                .ok_or_else(|| fail(format!("{key} must be a positive number")))
        };
        for option in parts {
            let is_model = matches!(kind, MethodKind::Model { .. });
            match (option.split_once('='), &mut kind) {
                (Some(("radius", r)), _) => method.radius = Some(seconds("radius", r)?),
                (Some(("then-search", t)), _) if is_model && method.then_search.is_none() => {
                    method.then_search = Some(ThenSearch::For(seconds("then-search", t)?))
                }
                (Some(("budget", t)), _) if is_model && method.then_search.is_none() => {
                    method.then_search = Some(ThenSearch::Until(seconds("budget", t)?))
                }
                (Some(("samples", n)), MethodKind::Model { samples, .. }) => {
                    *samples = n.parse().map_err(|_| fail("samples must be a number".into()))?
                }
                (Some(("temperature", t)), MethodKind::Model { temperature, .. }) => {
                    *temperature = t.parse().map_err(|e: crate::temperature::TemperatureError| fail(e.to_string()))?
                }
                (None, MethodKind::Model { symmetries, .. }) if option == "symmetries" => *symmetries = true,
                (Some(("beam", b)), MethodKind::Model { beam, .. }) => {
                    *beam = Some(b.parse().map_err(|e: crate::beam::BeamError| fail(e.to_string()))?)
                }
                (Some(("time", t)), MethodKind::Search { .. } | MethodKind::Exact) => {
                    method.time_limit = Some(seconds("time", t)?)
                }
                (Some(("iterations", n)), MethodKind::Search { .. }) => {
                    iterations = Some(n.parse().map_err(|_| fail("iterations must be a number".into()))?)
                }
                (Some(("samples" | "temperature" | "beam", _)) | None, _)
                    if ["samples", "temperature", "beam"].iter().any(|key| option.starts_with(key))
                        || option == "symmetries" =>
                {
                    return Err(fail("samples, temperature, beam and symmetries go with model:FILE".into()))
                }
                _ => return Err(fail(format!("unknown option {option:?} for {head}"))),
            }
        }
        if let MethodKind::Search { iterations: n } = &mut kind {
            *n = crate::search::SearchOptions::iterations_for(iterations, method.time_limit);
        }
        method.kind = kind;
        Ok(method)
    }
}

impl std::fmt::Display for Method {
    /// The text [`Method::from_str`](std::str::FromStr) reads back as this method, for a
    /// label without `=`, `,` or `:` (a label is written only then).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if !self.label.contains(['=', ',', ':']) {
            write!(f, "{}=", self.label)?;
        }
        match &self.kind {
            MethodKind::Greedy => f.write_str("greedy")?,
            MethodKind::Random => f.write_str("random")?,
            MethodKind::Search { iterations } => write!(f, "search,iterations={iterations}")?,
            MethodKind::Exact => f.write_str("exact")?,
            MethodKind::Model { file, samples, temperature, symmetries, beam } => {
                write!(f, "model:{file},samples={samples}")?;
                if *temperature != crate::temperature::Temperature::ONE {
                    write!(f, ",temperature={temperature}")?;
                }
                if let Some(beam) = beam {
                    write!(f, ",beam={beam}")?;
                }
                if *symmetries {
                    f.write_str(",symmetries")?;
                }
            }
        }
        if let Some(time) = self.time_limit {
            write!(f, ",time={time}")?;
        }
        if let Some(radius) = self.radius {
            write!(f, ",radius={radius}")?;
        }
        match self.then_search {
            Some(ThenSearch::For(seconds)) => write!(f, ",then-search={seconds}"),
            Some(ThenSearch::Until(seconds)) => write!(f, ",budget={seconds}"),
            None => Ok(()),
        }
    }
}

/// One method's results on one family.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BenchRow {
    pub family: String,
    pub method: String,
    /// ATCR in percent over the family's instances.
    pub atcr: Summary,
    /// Seconds per instance.
    pub seconds: Summary,
    /// Gap to the best method on this family, in percent.
    pub gap: f64,
    /// Why the method has no results on this family (it refused the instances).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub failed: Option<String>,
    /// Each instance's ATCR, in instance order (for [`paired`]).
    #[serde(skip)]
    pub per_instance: Vec<f64>,
}

/// One method against another on the same instances of a family: the mean of the
/// per-instance differences of their ATCR with its 95% interval, and on how many instances
/// the method is ahead, level and behind. Two methods scored on the same instances share
/// much of their spread, so this interval is narrower than the two unpaired ones and says
/// whether a gap between them is more than noise.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PairedRow {
    pub family: String,
    pub method: String,
    /// The method it is compared with.
    pub against: String,
    /// The method's ATCR less the other's, in points, instance by instance.
    pub difference: Summary,
    pub ahead: usize,
    pub level: usize,
    pub behind: usize,
}

/// Why a paired comparison cannot be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PairedError {
    #[error("no method is labelled {label:?} (the methods are: {methods})")]
    UnknownMethod { label: String, methods: String },
}

/// Whether `against` is one of the method labels `labels`, so that a run can refuse a
/// paired comparison before it measures anything.
pub fn check_against<'a>(labels: impl IntoIterator<Item = &'a str>, against: &str) -> Result<(), PairedError> {
    let mut methods: Vec<&str> = Vec::new();
    for label in labels {
        if label == against {
            return Ok(());
        }
        if !methods.contains(&label) {
            methods.push(label);
        }
    }
    Err(PairedError::UnknownMethod { label: against.to_string(), methods: methods.join(", ") })
}

/// Every method of each family against the one labelled `against`, on the instances both
/// solved (a method that refused a family's instances has no row there).
pub fn paired(rows: &[BenchRow], against: &str) -> Result<Vec<PairedRow>, PairedError> {
    check_against(rows.iter().map(|r| r.method.as_str()), against)?;
    let mut out = Vec::new();
    for base in rows.iter().filter(|r| r.method == against && r.failed.is_none()) {
        for row in rows.iter().filter(|r| r.family == base.family && r.method != against && r.failed.is_none()) {
            let differences: Vec<f64> = row.per_instance.iter().zip(&base.per_instance).map(|(a, b)| a - b).collect();
            let count = |keep: fn(f64) -> bool| differences.iter().filter(|&&d| keep(d)).count();
            out.push(PairedRow {
                family: row.family.clone(),
                method: row.method.clone(),
                against: against.to_string(),
                difference: Summary::of(&differences),
                ahead: count(|d| d > 0.0),
                level: count(|d| d == 0.0),
                behind: count(|d| d < 0.0),
            });
        }
    }
    Ok(out)
}

/// The paired comparisons as Markdown.
pub fn paired_markdown(rows: &[PairedRow]) -> String {
    let mut text = String::from(
        "| Instance | Method | Against | ATCR difference (points) | Ahead / level / behind |\n|---|---|---|---|---|\n",
    );
    let mut last = "";
    for row in rows {
        let family = if row.family == last { "" } else { row.family.as_str() };
        last = &row.family;
        text += &format!(
            "| {family} | {} | {} | {:+.3} ± {:.3} | {} / {} / {} |\n",
            row.method, row.against, row.difference.mean, row.difference.ci95, row.ahead, row.level, row.behind
        );
    }
    text
}

/// Fills in the gaps: within each family, relative to the highest mean ATCR.
pub fn fill_gaps(rows: &mut [BenchRow]) {
    let families: Vec<String> = rows.iter().map(|r| r.family.clone()).collect();
    for family in families {
        let best = rows
            .iter()
            .filter(|r| r.family == family && r.failed.is_none())
            .map(|r| r.atcr.mean)
            .fold(f64::NEG_INFINITY, f64::max);
        for row in rows.iter_mut().filter(|r| r.family == family && r.failed.is_none()) {
            row.gap = if best > 0.0 { 100.0 * (best - row.atcr.mean) / best } else { 0.0 };
        }
    }
}

/// The table as Markdown, the best ATCR of each family in bold.
pub fn markdown(rows: &[BenchRow]) -> String {
    let mut text = String::from("| Instance | Method | ATCR (%) | Time (s) | Gap (%) |\n|---|---|---|---|---|\n");
    let mut last = "";
    for row in rows {
        let family = if row.family == last { "" } else { row.family.as_str() };
        last = &row.family;
        if let Some(reason) = &row.failed {
            text += &format!("| {family} | {} | — ({reason}) | — | — |\n", row.method);
            continue;
        }
        let atcr = format!("{:.3} ± {:.3}", row.atcr.mean, row.atcr.ci95);
        let atcr = if row.gap == 0.0 { format!("**{atcr}**") } else { atcr };
        text += &format!("| {family} | {} | {atcr} | {:.5} | {:.2} |\n", row.method, row.seconds.mean, row.gap);
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn families_by_preset_and_by_name() {
        assert_eq!(Family::parse("T100U4").unwrap().config, Preset::find("T100U4").unwrap().config());
        let chain = Family::parse("T80U4-long-chain").unwrap();
        assert_eq!((chain.config.tasks, chain.config.uavs, chain.config.range), (80, 4, 2.0));
        assert_eq!(chain.config.structure, Structure::LongChain);
        assert_eq!(Family::parse("T30U2@1.2").unwrap().config.range, 1.2);
        assert!(Family::parse("T30").is_err());
        assert!(Family::parse("T30U2-spiral").is_err());
        assert!(Family::parse("T0U2").is_err());
        let changed = Family::parse("T40U3-long-chain@1.5+layout=ring+base=centre+deps=0.9+depth=5").unwrap();
        assert_eq!(changed.name, "T40U3-long-chain@1.5+layout=ring+base=centre+deps=0.9+depth=5");
        let c = &changed.config;
        assert_eq!((c.structure, c.tasks, c.uavs, c.range), (Structure::LongChain, 40, 3, 1.5));
        assert_eq!(
            (c.layout, c.base, c.anchor_probability, c.rings),
            (crate::Layout::Ring, crate::BasePlacement::Centre, 0.9, 6)
        );
        for (bad, says) in [
            ("T40U3+deps=2", "deps must be a probability"),
            ("T40U3+depth=0", "depth must be 1 to 20"),
            ("T40U3+colour=red", "unknown change"),
            ("T40U3+layout", "expected key=value"),
            ("T40U3+layout=spiral", "unknown task layout"),
        ] {
            let err = Family::parse(bad).unwrap_err().to_string();
            assert!(err.contains(says), "{bad}: {err}");
        }
        for name in ROBUSTNESS_FAMILIES {
            Family::parse(name).unwrap_or_else(|e| panic!("{name}: {e}"));
        }
    }

    /// A paired comparison is the summary of the instance-by-instance differences, family
    /// by family, against the named method only; it counts wins, ties and losses; a method
    /// that failed a family has no row there; an unknown label names the methods there are.
    #[test]
    fn paired_differences_are_taken_instance_by_instance() {
        let row = |family: &str, method: &str, values: &[f64], failed: bool| BenchRow {
            family: family.into(),
            method: method.into(),
            atcr: Summary::of(values),
            seconds: Summary::of(&[0.01]),
            gap: 0.0,
            failed: failed.then(|| "refused".to_string()),
            per_instance: values.to_vec(),
        };
        let rows = vec![
            row("A", "base", &[50.0, 60.0, 70.0, 80.0], false),
            row("A", "new", &[52.0, 60.0, 73.0, 79.0], false),
            row("B", "base", &[10.0, 20.0], false),
            row("B", "new", &[15.0, 25.0], false),
            row("B", "exact", &[], true),
        ];
        let compared = paired(&rows, "base").unwrap();
        assert_eq!(compared.len(), 2);
        let a = &compared[0];
        assert_eq!((a.family.as_str(), a.method.as_str(), a.against.as_str()), ("A", "new", "base"));
        assert_eq!(a.difference, Summary::of(&[2.0, 0.0, 3.0, -1.0]));
        assert_eq!((a.ahead, a.level, a.behind), (2, 1, 1));
        // Differences that do not vary: the interval is zero, however the means' intervals
        // overlap.
        assert_eq!((compared[1].difference.mean, compared[1].difference.ci95), (5.0, 0.0));
        assert!(rows[3].atcr.mean - rows[3].atcr.ci95 < rows[2].atcr.mean + rows[2].atcr.ci95);
        let table = paired_markdown(&compared);
        assert!(table.contains("| A | new | base | +1.000 ± "), "{table}");
        let err = paired(&rows, "search").unwrap_err().to_string();
        assert_eq!(err, "no method is labelled \"search\" (the methods are: base, new, exact)");
    }

    #[test]
    fn gaps_are_relative_to_the_best_of_each_family() {
        let row = |family: &str, method: &str, mean: f64| BenchRow {
            family: family.into(),
            method: method.into(),
            atcr: Summary { n: 10, mean, ci95: 1.0, std_dev: 1.0 },
            seconds: Summary { n: 10, mean: 0.01, ci95: 0.0, std_dev: 0.0 },
            gap: f64::NAN,
            failed: None,
            per_instance: Vec::new(),
        };
        let mut rows = vec![row("A", "x", 50.0), row("A", "y", 40.0), row("B", "x", 10.0), row("B", "y", 20.0)];
        fill_gaps(&mut rows);
        assert_eq!(rows.iter().map(|r| r.gap).collect::<Vec<_>>(), [0.0, 20.0, 50.0, 0.0]);
        let table = markdown(&rows);
        assert!(table.contains("| A | x | **50.000 ± 1.000** |"), "{table}");
        assert!(table.contains("|  | y | 40.000 ± 1.000 | 0.01000 | 20.00 |"), "{table}");
    }

    /// A method's text reads back as the method, for labelled methods written by hand and
    /// for every suite's.
    #[test]
    fn a_method_reads_back_from_its_text() {
        let written = [
            "greedy",
            "rnd=random",
            "s=search,time=0.5",
            "s=search,iterations=300",
            "s=search,time=2,iterations=1000",
            "e=exact,time=3",
            "m=model:models/a.c2t,samples=16,symmetries",
            "m=model:a.c2t,beam=4x2",
            "m=model:a.c2t,samples=2,beam=1x3,symmetries",
            "m=model:a.c2t,samples=8,temperature=0.5",
            "m=model:a.c2t,radius=0.3",
            "m=model:a.c2t,then-search=0.1",
            "m=model:a.c2t,budget=0.02",
        ];
        let models: Vec<SuiteModel> = ["c2t-ja", "am-joint", "no-cga", "no-pha", "no-ce"]
            .iter()
            .map(|v| SuiteModel { variant: v.to_string(), label: v.to_string(), file: format!("{v}.c2t") })
            .collect();
        let mut methods: Vec<Method> = written.iter().map(|t| t.parse().unwrap()).collect();
        for suite in Suite::ALL {
            for method in suite.methods(&models, 2.0) {
                match method {
                    SuiteMethod::Ready(method) => methods.push(method),
                    SuiteMethod::Missing { label, .. } => panic!("{label} is missing with every model given"),
                }
            }
        }
        for method in methods {
            let text = method.to_string();
            assert_eq!(text.parse::<Method>(), Ok(method), "{text}");
        }
        assert_eq!("search,time=0.5".parse::<Method>().unwrap().kind, MethodKind::Search { iterations: usize::MAX });
        assert_eq!("search".parse::<Method>().unwrap().kind, MethodKind::Search { iterations: 2000 });
    }

    /// Bad methods are refused with what is wrong.
    #[test]
    fn bad_methods_say_what_is_wrong() {
        for (text, says) in [
            ("oracle", "unknown solver \"oracle\""),
            ("a, b=greedy", "a label may not contain ',' or ':'"),
            ("x: y=model:a.c2t", "a label may not contain ',' or ':'"),
            ("greedy,samples=3", "samples, temperature, beam and symmetries go with model:FILE"),
            ("search,beam=2x2", "samples, temperature, beam and symmetries go with model:FILE"),
            ("greedy,temperature=0.5", "samples, temperature, beam and symmetries go with model:FILE"),
            ("model:a.c2t,samples=4,temperature=0", "temperature \"0\": write a positive number"),
            ("model:a.c2t,temperature=cold", "temperature \"cold\": write a positive number"),
            ("model:a.c2t,beam=4", "write WIDTHxEXPANSION"),
            ("model:a.c2t,beam=0x4", "write WIDTHxEXPANSION"),
            ("search,then-search=1", "unknown option \"then-search=1\""),
            ("model:a.c2t,then-search=1,budget=1", "unknown option \"budget=1\""),
            ("search,time=-1", "time must be a positive number"),
            ("model", "write model:FILE"),
            ("model:a.c2t,samples=many", "samples must be a number"),
        ] {
            let error = text.parse::<Method>().unwrap_err().to_string();
            assert!(error.contains(says), "{text}: {error}");
        }
    }
}
