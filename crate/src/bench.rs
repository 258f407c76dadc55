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
    /// structures (the structure tests).
    pub fn parse(text: &str) -> Result<Self, GeneratorError> {
        if let Ok(preset) = Preset::find(text) {
            return Ok(Self { name: preset.name.to_string(), config: preset.config() });
        }
        let bad = || GeneratorError::BadParameter(format!("family {text:?}: expected a preset or T<m>U<n>[-<structure>][@<range>]"));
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
        let config = GeneratorConfig::new(structure, tasks, uavs, range);
        crate::generator::generate(&config, 0, 0)?;
        Ok(Self { name: text.to_string(), config })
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
