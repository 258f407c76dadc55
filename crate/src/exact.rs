//! Exact solvers: a time-indexed mixed-integer model solved by HiGHS (feature `exact`),
//! and an exhaustive search over the MDP for tiny instances that cross-checks it.
//!
//! # The model
//! Rounds `k = 1..=K` (plus `K + 1`, when everyone is home). `x[u,k,i] = 1` when UAV `u`
//! is at node `i` after round `k`, node 0 meaning "back at the base for good"; arcs
//! `y[u,k,i,j] = 1` when it moves from `i` (after round `k - 1`) to `j` (after round `k`).
//!
//! - one node per UAV and round: `Σ_i x[u,k,i] = 1`; everyone starts at the base and is
//!   home after round `K + 1`;
//! - flow: `Σ_j y[u,k,i,j] = x[u,k-1,i]` and `Σ_i y[u,k,i,j] = x[u,k,j]`; from the base
//!   after round 1 the only arc is to the base (home is final);
//! - each task at most once: `Σ_{u,k} x[u,k,i] <= 1`;
//! - precedence `a -> b`: `Σ_u x[u,k,b] <= Σ_u Σ_{k'<k} x[u,k',a]` for every `k`;
//! - range: `Σ_{k,i,j} d_ij y[u,k,i,j] <= range_u`;
//! - objective: maximize `Σ r_i x[u,k,i]` over tasks.
//!
//! `K` is the most tasks any one route can hold: a route through a set of tasks is at least
//! the sum of their nearest-neighbour distances plus the way home from the nearest one, so
//! `K` is the largest count whose cheapest such sum fits the largest range. That keeps the
//! model exact, and its bound sound. Arcs no UAV can fly (out and home included) are left
//! out.

use crate::instance::{Instance, BASE, RANGE_TOLERANCE};
use crate::mdp::{Env, EnvOptions};
use crate::plan::Plan;

/// The most tasks one route can hold (see the module docs).
pub fn max_route_tasks(instance: &Instance) -> usize {
    let n = instance.num_nodes();
    let mut nearest: Vec<f64> = (1..n)
        .map(|i| (0..n).filter(|&j| j != i).map(|j| instance.distance(i, j)).fold(f64::INFINITY, f64::min))
        .collect();
    nearest.sort_by(f64::total_cmp);
    let home = (1..n).map(|i| instance.distance(i, BASE)).fold(f64::INFINITY, f64::min);
    let range = instance.uavs().iter().map(|u| u.range).fold(0.0, f64::max);
    let mut total = home;
    let mut count = 0;
    for d in nearest {
        if total + d > range + RANGE_TOLERANCE {
            break;
        }
        total += d;
        count += 1;
    }
    count
}

/// The best plan by exhaustive search over every joint action of every round, with a
/// bound on the reward still to be had. Only for tiny instances (a handful of tasks).
pub fn exhaustive(instance: &Instance) -> Plan {
    fn search(env: &Env<'_>, best: &mut (f64, Plan), remaining: f64) {
        if env.is_done() {
            if env.reward() > best.0 {
                *best = (env.reward(), env.plan());
            }
            return;
        }
        if env.reward() + remaining <= best.0 {
            return;
        }
        // Every complete joint action: each flying UAV takes an open node, tasks distinct.
        let mask = env.mask();
        let flying: Vec<usize> = (0..mask.uavs()).filter(|&u| !env.state().uavs[u].returned).collect();
        let mut choice = vec![0usize; flying.len()];
        fn assign(
            env: &Env<'_>,
            mask: &crate::mdp::Mask,
            flying: &[usize],
            at: usize,
            choice: &mut Vec<usize>,
            best: &mut (f64, Plan),
            remaining: f64,
        ) {
            if at == flying.len() {
                let mut next = env.clone();
                let pairs: Vec<(usize, usize)> = flying.iter().copied().zip(choice.iter().copied()).collect();
                if next.step_pairs(&pairs).is_ok() {
                    let gained: f64 = choice.iter().map(|&j| next.instance().reward(j)).sum();
                    search(&next, best, remaining - gained);
                }
                return;
            }
            for j in 0..mask.nodes() {
                if mask.get(flying[at], j) && (j == BASE || !choice[..at].contains(&j)) {
                    choice[at] = j;
                    assign(env, mask, flying, at + 1, choice, best, remaining);
                }
            }
        }
        assign(env, &mask, &flying, 0, &mut choice, best, remaining);
    }
    let env = Env::new(instance, EnvOptions::default());
    let mut best = (0.0, env.plan());
    search(&env, &mut best, instance.total_reward());
    best.1
}

#[cfg(feature = "exact")]
pub use mip::{solve_mip, MipError, MipOptions, MipResult};

/// How the exact solver's solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MipStatus {
    Optimal,
    TimeLimit,
    Other,
}

/// What the exact solver says about its plan: how the solve ended, the plan's objective, the
/// best bound, the relative gap, and the model's size.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct MipSummary {
    pub status: MipStatus,
    pub objective: f64,
    pub bound: f64,
    /// Relative gap `(bound - objective) / bound`, 0 when optimal.
    pub gap: f64,
    pub rounds: usize,
    pub variables: usize,
}

impl std::fmt::Display for MipSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "status {:?}, objective {}, bound {:.4}, gap {:.2}%, {} rounds, {} variables",
            self.status,
            self.objective,
            self.bound,
            100.0 * self.gap,
            self.rounds,
            self.variables
        )
    }
}

#[cfg(feature = "exact")]
mod mip {
    use highs::{Col, HighsModelStatus, RowProblem, Sense};
    use serde::Serialize;

    use super::{max_route_tasks, MipStatus, MipSummary};
    use crate::instance::{Instance, BASE};
    use crate::plan::Plan;
    use crate::validate::validate;

    /// Options of the MIP solver.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct MipOptions {
        /// HiGHS's time limit in seconds.
        pub time_limit: Option<f64>,
        /// Refuse models with more arc variables than this (they would not fit in memory or
        /// time). Default 2 million.
        pub max_arcs: usize,
    }

    impl Default for MipOptions {
        fn default() -> Self {
            Self { time_limit: None, max_arcs: 2_000_000 }
        }
    }

    /// The outcome: the best plan found, and what the solver says about it.
    #[derive(Debug, Clone, PartialEq, Serialize)]
    pub struct MipResult {
        pub plan: Plan,
        #[serde(flatten)]
        pub summary: MipSummary,
    }

    /// Why the MIP could not be solved.
    #[derive(Debug, Clone, PartialEq, thiserror::Error)]
    pub enum MipError {
        #[error(
            "the model would have {arcs} arc variables (limit {limit}): the instance is too large for the exact solver"
        )]
        TooLarge { arcs: usize, limit: usize },
        #[error("HiGHS failed: {0}")]
        Highs(String),
        #[error("HiGHS returned a plan that fails the validator: {0}; this is a bug")]
        Invalid(String),
    }

    /// Solves the time-indexed model; `warm` (a valid plan) is passed to HiGHS as a start.
    pub fn solve_mip(instance: &Instance, options: &MipOptions, warm: Option<&Plan>) -> Result<MipResult, MipError> {
        let (n, m1) = (instance.num_uavs(), instance.num_nodes());
        let rounds = max_route_tasks(instance);
        let last = rounds + 1;
        let reachable = |u: usize, i: usize, j: usize| {
            let range = instance.uavs()[u].range;
            instance.distance(BASE, i) + instance.distance(i, j) + instance.distance(j, BASE) <= range + 1e-9
        };
        // Count the arcs first, to refuse a model that cannot be built.
        let arcs: usize = (0..n)
            .map(|u| {
                (1..=last)
                    .map(|_| (0..m1).map(|i| (0..m1).filter(|&j| reachable(u, i, j)).count()).sum::<usize>())
                    .sum::<usize>()
            })
            .sum();
        if arcs > options.max_arcs {
            return Err(MipError::TooLarge { arcs, limit: options.max_arcs });
        }
        let mut problem = RowProblem::default();
        // x[u][k][i] for k in 1..=last.
        // Each variable with its index in the solution vector (columns count up from 0).
        let mut x: Vec<Vec<Vec<Option<Col>>>> = vec![vec![vec![None; m1]; last + 1]; n];
        let mut x_index: Vec<Vec<Vec<usize>>> = vec![vec![vec![usize::MAX; m1]; last + 1]; n];
        let mut values: Vec<f64> = Vec::new();
        let warm_at = |u: usize, k: usize| -> usize {
            warm.and_then(|p| p.routes.get(u)).and_then(|r| r.get(k - 1)).copied().unwrap_or(BASE)
        };
        for u in 0..n {
            for k in 1..=last {
                for i in 0..m1 {
                    if i != BASE && (k == last || !reachable(u, BASE, i)) {
                        continue;
                    }
                    let reward = instance.reward(i);
                    x_index[u][k][i] = problem.num_cols();
                    let col = if k == last && i == BASE {
                        problem.add_integer_column(0.0, 1.0..=1.0)
                    } else {
                        problem.add_integer_column(reward, 0.0..=1.0)
                    };
                    x[u][k][i] = Some(col);
                    values.push(f64::from(u8::from(warm_at(u, k) == i)));
                }
            }
        }
        // y[u][k][(i, j)]: the arcs out of and into each node, by UAV and round.
        type Arcs = Vec<Vec<Vec<Vec<(Col, f64)>>>>;
        let mut out_of: Arcs = vec![vec![vec![Vec::new(); m1]; last + 1]; n];
        let mut into: Arcs = vec![vec![vec![Vec::new(); m1]; last + 1]; n];
        let mut range_rows: Vec<Vec<(Col, f64)>> = vec![Vec::new(); n];
        for u in 0..n {
            for k in 1..=last {
                for i in 0..m1 {
                    // Before round 1 everyone is at the base; after it, the base means home for good.
                    if (k == 1 && i != BASE) || (k > 1 && x[u][k - 1][i].is_none()) {
                        continue;
                    }
                    for j in 0..m1 {
                        if x[u][k][j].is_none()
                            || !reachable(u, i, j)
                            || (i == j && i != BASE)
                            || (k > 1 && i == BASE && j != BASE)
                        {
                            continue;
                        }
                        let col = problem.add_integer_column(0.0, 0.0..=1.0);
                        let used = k == 1 && i == BASE && warm_at(u, 1) == j
                            || k > 1 && warm_at(u, k - 1) == i && warm_at(u, k) == j;
                        values.push(f64::from(u8::from(used)));
                        out_of[u][k][i].push((col, 1.0));
                        into[u][k][j].push((col, 1.0));
                        range_rows[u].push((col, instance.distance(i, j)));
                    }
                }
            }
        }
        for u in 0..n {
            for k in 1..=last {
                let row: Vec<(Col, f64)> = x[u][k].iter().flatten().map(|&c| (c, 1.0)).collect();
                problem.add_row(1.0..=1.0, &row);
                for i in 0..m1 {
                    // Flow out of i into round k equals being at i after round k - 1.
                    let mut row = out_of[u][k][i].clone();
                    if k == 1 {
                        if i == BASE {
                            problem.add_row(1.0..=1.0, &row);
                        }
                    } else if let Some(at) = x[u][k - 1][i] {
                        row.push((at, -1.0));
                        problem.add_row(0.0..=0.0, &row);
                    }
                    if let Some(at) = x[u][k][i] {
                        let mut row = into[u][k][i].clone();
                        row.push((at, -1.0));
                        problem.add_row(0.0..=0.0, &row);
                    }
                }
            }
            problem.add_row(..=instance.uavs()[u].range, &range_rows[u]);
        }
        let x = &x;
        for i in 1..m1 {
            let row: Vec<(Col, f64)> =
                x.iter().flat_map(|xu| (1..=last).filter_map(move |k| xu[k][i])).map(|c| (c, 1.0)).collect();
            problem.add_row(..=1.0, &row);
        }
        for &(a, b) in instance.dependencies() {
            for k in 1..=rounds {
                let mut row: Vec<(Col, f64)> = (0..n).filter_map(|u| x[u][k][b]).map(|c| (c, 1.0)).collect();
                if row.is_empty() {
                    continue;
                }
                row.extend((0..n).flat_map(|u| (1..k).filter_map(move |q| x[u][q][a])).map(|c| (c, -1.0)));
                problem.add_row(..=0.0, &row);
            }
        }
        let variables = problem.num_cols();
        let mut model = problem.try_optimise(Sense::Maximise).map_err(|e| MipError::Highs(format!("{e:?}")))?;
        model.make_quiet();
        model.set_option("threads", 1);
        model.set_option("mip_feasibility_tolerance", 1e-9);
        model.set_option("primal_feasibility_tolerance", 1e-9);
        if let Some(limit) = options.time_limit {
            model.set_option("time_limit", limit);
        }
        if warm.is_some_and(|p| validate(instance, p).is_valid()) {
            let _ = model.try_set_solution(Some(&values), None, None, None);
        }
        let solved = model.try_solve().map_err(|e| MipError::Highs(format!("{e:?}")))?;
        let status = match solved.status() {
            HighsModelStatus::Optimal => MipStatus::Optimal,
            HighsModelStatus::ReachedTimeLimit => MipStatus::TimeLimit,
            _ => MipStatus::Other,
        };
        let solution = solved.get_solution();
        let columns = solution.columns();
        let mut routes = vec![Vec::new(); n];
        for (u, route) in routes.iter_mut().enumerate() {
            for k in 1..=rounds {
                if let Some(i) =
                    (1..m1).find(|&i| x[u][k][i].is_some() && columns.get(x_index[u][k][i]).is_some_and(|&v| v > 0.5))
                {
                    route.push(i);
                }
            }
        }
        let plan = Plan { instance: instance.name().to_string(), routes };
        let report = validate(instance, &plan);
        if !report.is_valid() {
            if let Some(start) = warm.filter(|p| validate(instance, p).is_valid()) {
                // HiGHS found nothing better than the start before its limit.
                let objective = validate(instance, start).metrics.reward;
                let summary =
                    MipSummary { status, objective, bound: instance.total_reward(), gap: 1.0, rounds, variables };
                return Ok(MipResult { plan: start.clone(), summary });
            }
            return Err(MipError::Invalid(report.violations[0].to_string()));
        }
        let objective = report.metrics.reward;
        let bound =
            solved.double_info_value(c"mip_dual_bound").unwrap_or(instance.total_reward()).min(instance.total_reward());
        let bound = if status == MipStatus::Optimal { objective } else { bound.max(objective) };
        let gap = if bound > 0.0 { (bound - objective) / bound } else { 0.0 };
        Ok(MipResult { plan, summary: MipSummary { status, objective, bound, gap, rounds, variables } })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generator::{generate, GeneratorConfig, Structure};
    use crate::mdp::replay;
    use crate::policy::{rollout, GreedyPolicy};
    use crate::validate::validate;

    fn tiny(k: u64) -> Instance {
        let structure = Structure::ALL[k as usize % 4];
        let tasks = 3 + (k as usize % 5);
        let uavs = 1 + (k as usize % 2);
        let range = [0.9, 1.2, 1.6][k as usize % 3];
        generate(&GeneratorConfig::new(structure, tasks, uavs, range), 77, k).unwrap()
    }

    #[test]
    fn exhaustive_search_is_valid_and_at_least_greedy() {
        for k in 0..12 {
            let instance = tiny(k);
            let best = exhaustive(&instance);
            let report = validate(&instance, &best);
            assert!(report.is_valid());
            let greedy = rollout(&instance, EnvOptions::default(), &mut GreedyPolicy).unwrap();
            assert!(report.metrics.reward >= greedy.reward);
            assert_eq!(replay(&instance, &best, EnvOptions::default()).unwrap().reward(), report.metrics.reward);
        }
    }

    #[test]
    fn the_route_bound_holds_for_every_plan_we_find() {
        for k in 0..12 {
            let instance = tiny(k);
            let longest = exhaustive(&instance).routes.iter().map(Vec::len).max().unwrap_or(0);
            assert!(longest <= max_route_tasks(&instance));
        }
    }

    #[cfg(feature = "exact")]
    #[test]
    fn the_mip_agrees_with_exhaustive_search_on_tiny_instances() {
        for k in 0..16 {
            let instance = tiny(k);
            let exact = solve_mip(&instance, &MipOptions::default(), None).unwrap();
            let best = validate(&instance, &exhaustive(&instance)).metrics.reward;
            assert_eq!(exact.summary.status, MipStatus::Optimal, "instance {k}");
            assert!(validate(&instance, &exact.plan).is_valid());
            assert!(
                (exact.summary.objective - best).abs() < 1e-9,
                "instance {k}: MIP {} vs exhaustive {best}",
                exact.summary.objective
            );
            assert!(exact.summary.gap.abs() < 1e-9);
            // A warm start changes nothing about the optimum.
            let greedy = rollout(&instance, EnvOptions::default(), &mut GreedyPolicy).unwrap();
            let warm = solve_mip(&instance, &MipOptions::default(), Some(&greedy.plan)).unwrap();
            assert!((warm.summary.objective - best).abs() < 1e-9);
        }
    }

    /// A model over the arc limit is refused before HiGHS sees it, with the sizes named.
    #[cfg(feature = "exact")]
    #[test]
    fn the_mip_refuses_models_over_its_arc_limit() {
        let instance = tiny(3);
        let err = solve_mip(&instance, &MipOptions { max_arcs: 10, ..Default::default() }, None).unwrap_err();
        assert!(matches!(err, MipError::TooLarge { limit: 10, .. }), "{err:?}");
        assert!(err.to_string().contains("too large for the exact solver"), "{err}");
    }

    /// Stopped by its time limit on an instance it cannot close in that time, the MIP says
    /// so, returns a valid plan no worse than its warm start, and a bound no lower than it.
    #[cfg(feature = "exact")]
    #[test]
    fn the_mip_stops_at_its_time_limit_with_a_valid_plan() {
        let instance = generate(&GeneratorConfig::new(Structure::Mixed, 60, 4, 1.8), 5, 0).unwrap();
        let greedy = rollout(&instance, EnvOptions::default(), &mut GreedyPolicy).unwrap();
        let started = std::time::Instant::now();
        let result =
            solve_mip(&instance, &MipOptions { time_limit: Some(0.5), ..Default::default() }, Some(&greedy.plan))
                .unwrap();
        assert!(started.elapsed().as_secs_f64() < 60.0, "a 0.5 s limit took {:?}", started.elapsed());
        assert_eq!(result.summary.status, MipStatus::TimeLimit);
        let report = validate(&instance, &result.plan);
        assert!(report.is_valid(), "{:?}", report.violations);
        assert!(result.summary.objective >= greedy.reward - 1e-9);
        assert!((result.summary.objective - report.metrics.reward).abs() < 1e-9);
        assert!(result.summary.bound >= result.summary.objective - 1e-9 && result.summary.gap >= 0.0);
    }
}
