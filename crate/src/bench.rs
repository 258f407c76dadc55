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

/// The paper's three experiments (section V), each a set of families and methods.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Suite {
    /// Table I: T80U4 to T200U6, Mixed, range 1.8.
    Scale,
    /// Table II: T120U4, range 2.0, the four structures, with the ablations.
    Structures,
    /// Table III: T150U6 Mixed under perception radii from full information down to 0.2.
    Observability,
    /// Ours, not the paper's: families that differ from the training mix in what a user
    /// would change (the base, where the tasks lie, how many dependencies and how deep,
    /// sizes, team sizes, ranges, small hand-sized instances), with the greedy heuristic,
    /// the search and every model of the index. See [`ROBUSTNESS_FAMILIES`].
    Robustness,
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

/// One method of a suite: a `--solver` spec (see `c2t bench --help`) with its label.
#[derive(Debug, Clone, PartialEq)]
pub struct SuiteMethod {
    pub spec: String,
    /// Why it is left out (a model that is not shipped), if it is.
    pub missing: Option<String>,
}

impl Suite {
    pub const ALL: [Suite; 4] = [Suite::Scale, Suite::Structures, Suite::Observability, Suite::Robustness];

    pub fn name(self) -> &'static str {
        match self {
            Suite::Scale => "scale",
            Suite::Structures => "structures",
            Suite::Observability => "observability",
            Suite::Robustness => "robustness",
        }
    }

    pub fn parse(text: &str) -> Result<Self, String> {
        crate::parse_name(text, &Self::ALL, Self::name, "suite")
    }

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
        let model = |variant: &str| models.iter().find(|m| m.variant == variant);
        let with_model = |variant: &str, label: &str, options: &str| match model(variant) {
            Some(m) => SuiteMethod { spec: format!("{label}=model:{}{options}", m.file), missing: None },
            None => {
                SuiteMethod { spec: label.to_string(), missing: Some(format!("no {variant} model in the model index")) }
            }
        };
        let plain = |spec: String| SuiteMethod { spec, missing: None };
        match self {
            Suite::Scale | Suite::Structures => {
                let mut methods = vec![
                    plain(format!("exact {time} s=exact,time={time}")),
                    plain(format!("search {time} s=search,time={time},iterations=1000000000")),
                    plain("greedy heuristic=greedy".to_string()),
                    with_model("am-joint", "AM-joint", ""),
                    with_model("c2t-ja", "C2T-JA", ""),
                    with_model("c2t-ja", "C2T-JA best of 16 ×8", ",samples=16,symmetries"),
                    with_model("c2t-ja", &format!("C2T-JA + search {time} s"), &format!(",then-search={time}")),
                ];
                if self == Suite::Structures {
                    methods.push(with_model("no-cga", "w/o CGA", ""));
                    methods.push(with_model("no-pha", "w/o PHA", ""));
                    methods.push(with_model("no-ce", "w/o CE", ""));
                }
                methods
            }
            Suite::Robustness => vec![
                plain(format!("search {time} s=search,time={time}")),
                plain("greedy heuristic=greedy".to_string()),
                with_model("c2t-ja", "C2T-JA", ""),
                with_model("am-joint", "AM-joint", ""),
                with_model("no-cga", "w/o CGA", ""),
                with_model("no-pha", "w/o PHA", ""),
                with_model("no-ce", "w/o CE", ""),
            ],
            Suite::Observability => {
                let mut methods = vec![with_model("c2t-ja", "C2T-JA static", "")];
                for radius in ["0.5", "0.4", "0.3", "0.2"] {
                    methods.push(with_model(
                        "c2t-ja",
                        &format!("C2T-JA radius {radius}"),
                        &format!(",radius={radius}"),
                    ));
                }
                methods
            }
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

    #[test]
    fn gaps_are_relative_to_the_best_of_each_family() {
        let row = |family: &str, method: &str, mean: f64| BenchRow {
            family: family.into(),
            method: method.into(),
            atcr: Summary { n: 10, mean, ci95: 1.0, std_dev: 1.0 },
            seconds: Summary { n: 10, mean: 0.01, ci95: 0.0, std_dev: 0.0 },
            gap: f64::NAN,
            failed: None,
        };
        let mut rows = vec![row("A", "x", 50.0), row("A", "y", 40.0), row("B", "x", 10.0), row("B", "y", 20.0)];
        fill_gaps(&mut rows);
        assert_eq!(rows.iter().map(|r| r.gap).collect::<Vec<_>>(), [0.0, 20.0, 50.0, 0.0]);
        let table = markdown(&rows);
        assert!(table.contains("| A | x | **50.000 ± 1.000** |"), "{table}");
        assert!(table.contains("|  | y | 40.000 ± 1.000 | 0.01000 | 20.00 |"), "{table}");
    }
}
