//! An anytime large-neighbourhood search for the discrete-round problem.
//!
//! A solution is a set of routes; a task's round is its position in its route plus one.
//! It is feasible when every route fits its UAV's range (with the way home) and every
//! visited task's prerequisites are visited in strictly earlier rounds. Inserting a task
//! shifts the rounds of everything after it in its route, and removing one pulls them in,
//! so every move is checked against the dependencies of the tasks it shifts.
//!
//! Each iteration destroys part of the current solution (random, worst-detour, related by
//! distance, or a dependency chain; removing a task also removes its visited dependents, so
//! no visited task ever lacks a prerequisite) and repairs it by greedy or regret-2
//! insertion of every unvisited task that fits. The candidate is accepted by simulated
//! annealing on `reward - 1e-3 * distance` (more tasks first, then shorter routes); the
//! best solution seen is kept. Deterministic for a seed under an iteration limit.
//!
//! [`improve_after`] keeps the first rounds of its start as they are and searches only
//! the rest: the teacher that takes over an episode part-way, for imitation on the states
//! a policy reaches itself (see `TeacherStart::PolicyPrefix` in `train`).

use crate::instance::{Instance, BASE, RANGE_TOLERANCE};
use crate::plan::Plan;
use crate::rng::Rng;

/// Limits and knobs of the search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchOptions {
    /// Stop after this many iterations.
    pub iterations: usize,
    /// Seed of every random choice.
    pub seed: u64,
    /// Largest share of the visited tasks one destroy step removes. Default 0.3.
    pub max_destroy_share: f64,
    /// Starting temperature of the acceptance rule, in objective units. Default 1.0.
    pub start_temperature: f64,
}

impl SearchOptions {
    /// The iteration limit for the limits a user gave: the iterations given, else none when a
    /// time limit is the stop, else the default's.
    pub fn iterations_for(iterations: Option<usize>, time_limit: Option<f64>) -> usize {
        match (iterations, time_limit) {
            (Some(n), _) => n,
            (None, Some(_)) => usize::MAX,
            (None, None) => Self::default().iterations,
        }
    }
}

impl Default for SearchOptions {
    fn default() -> Self {
        Self { iterations: 2000, seed: 0, max_destroy_share: 0.3, start_temperature: 1.0 }
    }
}

/// A candidate solution with its bookkeeping.
#[derive(Debug, Clone, PartialEq)]
struct Solution {
    routes: Vec<Vec<usize>>,
    /// `place[t] = Some((route, position))` for visited tasks.
    place: Vec<Option<(usize, usize)>>,
    lengths: Vec<f64>,
    /// `fixed[r]`: how many leading tasks of route `r` no move may touch (the kept rounds).
    fixed: Vec<usize>,
    /// `closed[r]`: route `r`'s UAV went home within the kept rounds, so nothing joins it.
    closed: Vec<bool>,
}

/// How many nearest tasks the exchange and relocate moves consider for each task.
const NEIGHBOURS: usize = 8;
/// Most rounds of local moves in one polish.
const POLISH_PASSES: usize = 4;

/// Weight of distance against reward in the objective: ties in reward go to shorter routes.
const DISTANCE_WEIGHT: f64 = 1e-3;

impl Solution {
    fn from_routes(instance: &Instance, routes: Vec<Vec<usize>>) -> Self {
        let count = routes.len();
        let mut solution = Self {
            place: vec![None; instance.num_nodes()],
            lengths: vec![0.0; count],
            routes,
            fixed: vec![0; count],
            closed: vec![false; count],
        };
        solution.reindex(instance);
        solution
    }

    /// Keeps the first `rounds` rounds as they are. A route of `m` tasks goes home in round
    /// `m + 1`, so one shorter than `rounds` is closed, and the others keep their first
    /// `rounds` tasks.
    fn keep_rounds(&mut self, rounds: usize) {
        for (r, route) in self.routes.iter().enumerate() {
            self.fixed[r] = route.len().min(rounds);
            self.closed[r] = route.len() < rounds;
        }
    }

    /// Whether a move may take `task` out of its place: visited, and after the kept rounds.
    fn is_movable(&self, task: usize) -> bool {
        self.place[task].is_some_and(|(r, p)| p >= self.fixed[r])
    }

    /// The visited tasks that moves may touch, in route order.
    fn movable(&self) -> Vec<usize> {
        self.routes.iter().enumerate().flat_map(|(r, route)| route[self.fixed[r]..].iter().copied()).collect()
    }

    fn reindex(&mut self, instance: &Instance) {
        self.place.iter_mut().for_each(|p| *p = None);
        for (r, route) in self.routes.iter().enumerate() {
            for (p, &t) in route.iter().enumerate() {
                self.place[t] = Some((r, p));
            }
            self.lengths[r] = route_length(instance, route.iter().copied());
        }
    }

    /// The nodes either side of the gap before position `slot` of `route`, where an
    /// insertion at `slot` goes (the base past either end).
    fn gap(&self, route: usize, slot: usize) -> (usize, usize) {
        let nodes = &self.routes[route];
        (if slot == 0 { BASE } else { nodes[slot - 1] }, nodes.get(slot).copied().unwrap_or(BASE))
    }

    /// The nodes either side of the task at `position` of `route`.
    fn around(&self, route: usize, position: usize) -> (usize, usize) {
        (self.gap(route, position).0, self.routes[route].get(position + 1).copied().unwrap_or(BASE))
    }

    fn round(&self, task: usize) -> Option<usize> {
        self.place[task].map(|(_, p)| p + 1)
    }

    fn reward(&self, instance: &Instance) -> f64 {
        self.routes.iter().flatten().fold(0.0, |total, &t| total + instance.reward(t))
    }

    fn objective(&self, instance: &Instance) -> f64 {
        self.reward(instance) - DISTANCE_WEIGHT * self.lengths.iter().sum::<f64>()
    }

    fn is_feasible(&self, instance: &Instance) -> bool {
        self.lengths.iter().zip(instance.uavs()).all(|(l, u)| *l <= u.range + RANGE_TOLERANCE)
            && instance.dependencies().iter().all(|&(a, b)| match (self.round(a), self.round(b)) {
                (_, None) => true,
                (Some(ra), Some(rb)) => ra < rb,
                (None, Some(_)) => false,
            })
    }

    /// Whether `task` may go into `route` at `position`: range with the detour, its
    /// prerequisites strictly earlier, and every shifted task still strictly before its
    /// visited dependents. Returns the added distance.
    fn insertion_cost(&self, instance: &Instance, task: usize, route: usize, position: usize) -> Option<f64> {
        let nodes = &self.routes[route];
        let (before, after) = self.gap(route, position);
        let added = detour(instance, before, task, after);
        if self.lengths[route] + added > instance.uavs()[route].range + RANGE_TOLERANCE {
            return None;
        }
        // Recompute exactly in route order, so that the check agrees with the validator.
        let round = position + 1;
        if instance.prerequisites(task).iter().any(|&p| self.round(p).is_none_or(|rp| rp >= round)) {
            return None;
        }
        for &shifted in &nodes[position..] {
            let new_round = self.round(shifted).expect("visited") + 1;
            for &d in instance.successors(shifted) {
                if let Some((dr, dp)) = self.place[d] {
                    if dr != route && dp < new_round {
                        return None;
                    }
                }
            }
        }
        let trial = nodes[..position].iter().copied().chain([task]).chain(nodes[position..].iter().copied());
        if route_length(instance, trial) > instance.uavs()[route].range + RANGE_TOLERANCE {
            return None;
        }
        Some(added)
    }

    fn insert(&mut self, instance: &Instance, task: usize, route: usize, position: usize) {
        self.routes[route].insert(position, task);
        for (p, &t) in self.routes[route].iter().enumerate().skip(position) {
            self.place[t] = Some((route, p));
        }
        self.lengths[route] = route_length(instance, self.routes[route].iter().copied());
    }

    /// Removes the tasks and every visited task that depends on them, then any task whose
    /// prerequisites the shift in rounds has put too late, until the solution is feasible.
    fn remove(&mut self, instance: &Instance, tasks: &[usize]) {
        let mut doomed = vec![false; instance.num_nodes()];
        let mut stack: Vec<usize> = tasks.to_vec();
        while let Some(t) = stack.pop() {
            if doomed[t] || self.place[t].is_none() {
                continue;
            }
            // A kept task's dependents are in later rounds, which are never kept before it.
            debug_assert!(self.is_movable(t), "task {t} is in a kept round");
            doomed[t] = true;
            stack.extend(instance.successors(t).iter().copied().filter(|&d| self.place[d].is_some()));
        }
        loop {
            for route in &mut self.routes {
                route.retain(|&t| !doomed[t]);
            }
            self.reindex(instance);
            // Pulling tasks to earlier rounds can put them level with a prerequisite in
            // another route; those go too, with their dependents.
            let late: Vec<usize> = instance
                .dependencies()
                .iter()
                .filter(|&&(a, b)| matches!((self.round(a), self.round(b)), (Some(ra), Some(rb)) if ra >= rb))
                .map(|&(_, b)| b)
                .collect();
            if late.is_empty() {
                return;
            }
            let mut stack = late;
            while let Some(t) = stack.pop() {
                if !doomed[t] && self.place[t].is_some() {
                    doomed[t] = true;
                    stack.extend(instance.successors(t).iter().copied().filter(|&d| self.place[d].is_some()));
                }
            }
        }
    }

    /// Every feasible insertion of `task`, as `(cost, route, position)`.
    fn insertions(&self, instance: &Instance, task: usize) -> Vec<(f64, usize, usize)> {
        let mut options = Vec::new();
        for route in (0..self.routes.len()).filter(|&r| !self.closed[r]) {
            for position in self.fixed[route]..=self.routes[route].len() {
                if let Some(cost) = self.insertion_cost(instance, task, route, position) {
                    options.push((cost, route, position));
                }
            }
        }
        options
    }

    /// Inserts unvisited tasks one at a time until none fits: the cheapest insertion
    /// (greedy), or the task that loses most if not placed now (regret-2).
    fn repair(&mut self, instance: &Instance, regret: bool, rng: &mut Rng) {
        loop {
            let mut best: Option<(f64, usize, usize, usize)> = None;
            let mut unvisited: Vec<usize> = (1..instance.num_nodes()).filter(|&t| self.place[t].is_none()).collect();
            rng.shuffle(&mut unvisited);
            for task in unvisited {
                let mut options = self.insertions(instance, task);
                if options.is_empty() {
                    continue;
                }
                options.sort_by(|a, b| a.0.total_cmp(&b.0));
                let (cost, route, position) = options[0];
                // Higher reward first; among equal rewards the cheaper, or the more regretted.
                let key = if regret {
                    let second = options.get(1).map_or(f64::INFINITY, |o| o.0);
                    -(instance.reward(task) * 1e3) - (second - cost).min(1e3)
                } else {
                    -(instance.reward(task) * 1e3) + cost
                };
                if best.is_none_or(|b| key < b.0) {
                    best = Some((key, task, route, position));
                }
            }
            match best {
                Some((_, task, route, position)) => self.insert(instance, task, route, position),
                None => return,
            }
        }
    }

    /// Every visited task, kept or not; the tests' view of what a move kept.
    #[cfg(test)]
    fn visited(&self) -> Vec<usize> {
        self.routes.iter().flatten().copied().collect()
    }

    /// The local moves that keep every visited task and shorten the routes, applied until
    /// none helps (at most `passes` rounds of all three): reversing a segment of a route
    /// (2-opt), exchanging two tasks between routes, and relocating a task to another
    /// route. Each keeps the plan feasible: ranges are recomputed exactly in route order,
    /// and every dependency stays strictly earlier in rounds. Shorter routes leave range
    /// for the next repair to spend. Returns whether anything changed.
    fn polish(&mut self, instance: &Instance, neighbours: &[Vec<usize>], passes: usize) -> bool {
        let mut changed = false;
        for _ in 0..passes {
            let mut improved = false;
            for route in 0..self.routes.len() {
                improved |= self.two_opt(instance, route);
            }
            improved |= self.exchange(instance, neighbours);
            improved |= self.relocate(instance, neighbours);
            if !improved {
                break;
            }
            changed = true;
        }
        changed
    }

    /// Whether `route` may take the order `trial` (the same tasks, or with one task swapped
    /// in from another route, whose own round is given by `elsewhere`): every prerequisite
    /// strictly earlier and every visited dependent strictly later, and the range kept.
    fn route_fits(
        &self,
        instance: &Instance,
        route: usize,
        trial: &[usize],
        elsewhere: &dyn Fn(usize) -> Option<usize>,
    ) -> bool {
        if route_length(instance, trial.iter().copied()) > instance.uavs()[route].range + RANGE_TOLERANCE {
            return false;
        }
        let in_trial = |t: usize| trial.iter().position(|&x| x == t).map(|p| p + 1);
        let round_of = |t: usize| in_trial(t).or_else(|| elsewhere(t));
        trial.iter().enumerate().all(|(p, &t)| {
            let round = p + 1;
            instance.prerequisites(t).iter().all(|&q| round_of(q).is_some_and(|rq| rq < round))
                && instance.successors(t).iter().all(|&d| round_of(d).is_none_or(|rd| rd > round))
        })
    }

    /// 2-opt within one route: the first segment reversal that shortens it and keeps the
    /// rounds' order of dependencies.
    fn two_opt(&mut self, instance: &Instance, route: usize) -> bool {
        let nodes = self.routes[route].clone();
        let at = |p: isize| if p < 0 || p as usize >= nodes.len() { BASE } else { nodes[p as usize] };
        for i in self.fixed[route]..nodes.len() {
            for j in i + 1..nodes.len() {
                let (before, first, last, after) = (at(i as isize - 1), nodes[i], nodes[j], at(j as isize + 1));
                let delta = instance.distance(before, last) + instance.distance(first, after)
                    - instance.distance(before, first)
                    - instance.distance(last, after);
                if delta >= -1e-12 {
                    continue;
                }
                let mut trial = nodes.clone();
                trial[i..=j].reverse();
                let elsewhere = |t: usize| self.place[t].filter(|&(r, _)| r != route).map(|(_, p)| p + 1);
                if self.route_fits(instance, route, &trial, &elsewhere) {
                    self.routes[route] = trial;
                    self.reindex(instance);
                    return true;
                }
            }
        }
        false
    }

    /// Exchanges between routes: the first swap of a task with one of its neighbours in
    /// another route (each keeping the other's position, so no other round moves) that
    /// shortens the two routes together.
    fn exchange(&mut self, instance: &Instance, neighbours: &[Vec<usize>]) -> bool {
        for a in self.movable() {
            for &b in &neighbours[a] {
                let (Some((ra, pa)), Some((rb, pb))) = (self.place[a], self.place[b]) else { continue };
                if ra == rb || !self.is_movable(b) {
                    continue;
                }
                let delta = |route: usize, position: usize, old: usize, new: usize| {
                    let (before, after) = self.around(route, position);
                    instance.distance(before, new) + instance.distance(new, after)
                        - instance.distance(before, old)
                        - instance.distance(old, after)
                };
                if delta(ra, pa, a, b) + delta(rb, pb, b, a) >= -1e-12 {
                    continue;
                }
                let (mut trial_a, mut trial_b) = (self.routes[ra].clone(), self.routes[rb].clone());
                trial_a[pa] = b;
                trial_b[pb] = a;
                let swapped = |t: usize| match t {
                    _ if t == a => Some(pb + 1),
                    _ if t == b => Some(pa + 1),
                    _ => self.round(t),
                };
                let outside_a =
                    |t: usize| if self.place[t].is_some_and(|(r, _)| r == ra) && t != a { None } else { swapped(t) };
                let outside_b =
                    |t: usize| if self.place[t].is_some_and(|(r, _)| r == rb) && t != b { None } else { swapped(t) };
                if self.route_fits(instance, ra, &trial_a, &outside_a)
                    && self.route_fits(instance, rb, &trial_b, &outside_b)
                {
                    self.routes[ra] = trial_a;
                    self.routes[rb] = trial_b;
                    self.reindex(instance);
                    return true;
                }
            }
        }
        false
    }

    /// Relocation between routes: the first move of a task next to one of its neighbours
    /// in another route that saves more distance where it leaves than it costs where it
    /// arrives, with the whole plan checked afterwards (the tasks after it in its old route
    /// move a round earlier, those in the new one a round later).
    fn relocate(&mut self, instance: &Instance, neighbours: &[Vec<usize>]) -> bool {
        for task in self.movable() {
            let (from, position) = self.place[task].expect("visited");
            let (before, after) = self.around(from, position);
            let saving = detour(instance, before, task, after);
            for &near in &neighbours[task] {
                let Some((to, near_position)) = self.place[near] else { continue };
                if to == from || self.closed[to] {
                    continue;
                }
                for slot in [near_position, near_position + 1].into_iter().filter(|&slot| slot >= self.fixed[to]) {
                    let (a, b) = self.gap(to, slot);
                    let cost = detour(instance, a, task, b);
                    if cost >= saving - 1e-12 || self.lengths[to] + cost > instance.uavs()[to].range + RANGE_TOLERANCE {
                        continue;
                    }
                    let mut candidate = self.clone();
                    candidate.routes[from].remove(position);
                    candidate.routes[to].insert(slot, task);
                    candidate.reindex(instance);
                    if candidate.is_feasible(instance) {
                        *self = candidate;
                        return true;
                    }
                }
            }
        }
        false
    }
}

/// Each task's nearest other tasks, the candidates of the exchange and relocate moves.
fn nearest_tasks(instance: &Instance, count: usize) -> Vec<Vec<usize>> {
    (0..instance.num_nodes())
        .map(|t| {
            if t == BASE {
                return Vec::new();
            }
            let mut others: Vec<usize> = (1..instance.num_nodes()).filter(|&o| o != t).collect();
            others.sort_by(|&a, &b| instance.distance(t, a).total_cmp(&instance.distance(t, b)));
            others.truncate(count);
            others
        })
        .collect()
}

/// The distance added by visiting `task` between `before` and `after`.
fn detour(instance: &Instance, before: usize, task: usize, after: usize) -> f64 {
    instance.distance(before, task) + instance.distance(task, after) - instance.distance(before, after)
}

/// The closed route's length, summed leg by leg in route order as the validator sums it.
fn route_length(instance: &Instance, route: impl IntoIterator<Item = usize>) -> f64 {
    let mut length = 0.0;
    let mut at = instance.base();
    for t in route {
        let next = instance.pos(t);
        length += at.distance(next);
        at = next;
    }
    length + at.distance(instance.base())
}

/// The tasks a destroy step removes.
fn destroy(instance: &Instance, solution: &Solution, options: &SearchOptions, rng: &mut Rng) -> Vec<usize> {
    let visited = solution.movable();
    if visited.is_empty() {
        return Vec::new();
    }
    let most = ((visited.len() as f64 * options.max_destroy_share).ceil() as usize).max(1);
    let count = rng.between(1, most);
    match rng.below(4) {
        // Random tasks.
        0 => {
            let mut picked = visited;
            rng.shuffle(&mut picked);
            picked.truncate(count);
            picked
        }
        // The largest detours.
        1 => {
            let mut scored: Vec<(f64, usize)> = visited
                .iter()
                .map(|&t| {
                    let (r, p) = solution.place[t].expect("visited");
                    let (before, after) = solution.around(r, p);
                    (detour(instance, before, t, after) * rng.uniform(0.8, 1.2), t)
                })
                .collect();
            scored.sort_by(|a, b| b.0.total_cmp(&a.0));
            scored.into_iter().take(count).map(|(_, t)| t).collect()
        }
        // Tasks near a random one.
        2 => {
            let seed = *rng.choose(&visited).expect("not empty");
            let mut near = visited;
            near.sort_by(|&a, &b| instance.distance(seed, a).total_cmp(&instance.distance(seed, b)));
            near.truncate(count);
            near
        }
        // A dependency chain: a task and its prerequisites up the graph (its dependents go
        // with it in `remove`).
        _ => {
            let mut chain = vec![*rng.choose(&visited).expect("not empty")];
            let mut i = 0;
            while i < chain.len() && chain.len() < count {
                let prerequisites: Vec<usize> = instance.prerequisites(chain[i]).to_vec();
                chain.extend(prerequisites.into_iter().filter(|&p| solution.is_movable(p)));
                i += 1;
            }
            chain
        }
    }
}

/// Progress of a run, reported every so often.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchProgress {
    pub iteration: usize,
    pub best_reward: f64,
    pub current_reward: f64,
}

/// Improves `start` (a valid plan, such as the greedy policy's or a model's) by large
/// neighbourhood search. `keep_going` is asked before every iteration, with the progress
/// so far, and stops the search when it returns false (a time limit or an interrupt); the
/// best plan found is returned either way. An invalid `start` is replaced by empty routes.
pub fn improve(
    instance: &Instance,
    start: &Plan,
    options: &SearchOptions,
    keep_going: &mut dyn FnMut(SearchProgress) -> bool,
) -> Plan {
    improve_after(instance, start, 0, options, keep_going)
}

/// As [`improve`], but the first `kept_rounds` rounds of `start` stay as they are: each
/// route keeps its first `kept_rounds` tasks, a UAV that went home within them stays home,
/// and only what comes after is searched. The result is the teacher's completion of an
/// episode someone else began. An invalid `start` is replaced by empty routes, and then
/// nothing is kept.
pub fn improve_after(
    instance: &Instance,
    start: &Plan,
    kept_rounds: usize,
    options: &SearchOptions,
    keep_going: &mut dyn FnMut(SearchProgress) -> bool,
) -> Plan {
    let mut rng = Rng::seed_from(options.seed);
    let valid_start = crate::validate::validate(instance, start).is_valid();
    let routes = if valid_start { start.routes.clone() } else { vec![Vec::new(); instance.num_uavs()] };
    let neighbours = nearest_tasks(instance, NEIGHBOURS);
    let mut current = Solution::from_routes(instance, routes);
    if valid_start {
        current.keep_rounds(kept_rounds);
    }
    current.repair(instance, false, &mut rng);
    if current.polish(instance, &neighbours, POLISH_PASSES) {
        current.repair(instance, false, &mut rng);
    }
    let mut best = current.clone();
    let (mut current_value, mut best_value) = (current.objective(instance), best.objective(instance));
    for iteration in 0..options.iterations {
        let progress =
            SearchProgress { iteration, best_reward: best.reward(instance), current_reward: current.reward(instance) };
        if !keep_going(progress) {
            break;
        }
        let mut candidate = current.clone();
        let removed = destroy(instance, &candidate, options, &mut rng);
        candidate.remove(instance, &removed);
        candidate.repair(instance, rng.chance(0.5), &mut rng);
        // Local moves are dearer than a destroy-and-repair step, so they are spent where
        // they pay: on a candidate that would be the best so far.
        if candidate.objective(instance) > best_value + 1e-12 && candidate.polish(instance, &neighbours, POLISH_PASSES)
        {
            candidate.repair(instance, false, &mut rng);
        }
        debug_assert!(candidate.is_feasible(instance));
        let value = candidate.objective(instance);
        let temperature = options.start_temperature * (1.0 - iteration as f64 / options.iterations as f64).max(1e-3);
        if value >= current_value || rng.chance(((value - current_value) / temperature).exp()) {
            current = candidate;
            current_value = value;
            if value > best_value + 1e-12 {
                best = current.clone();
                best_value = value;
            }
        }
    }
    Plan { instance: instance.name().to_string(), routes: best.routes }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generator::{generate, GeneratorConfig, Structure};
    use crate::mdp::EnvOptions;
    use crate::policy::{rollout, GreedyPolicy};
    use crate::validate::validate;

    #[test]
    fn search_never_does_worse_than_its_start_and_stays_valid() {
        for (k, structure) in Structure::ALL.into_iter().enumerate() {
            let instance = generate(&GeneratorConfig::new(structure, 40, 3, 1.5), 5, k as u64).unwrap();
            let greedy = rollout(&instance, EnvOptions::default(), &mut GreedyPolicy).unwrap();
            let options = SearchOptions { iterations: 300, seed: 1, ..SearchOptions::default() };
            let plan = improve(&instance, &greedy.plan, &options, &mut |_| true);
            let report = validate(&instance, &plan);
            assert!(report.is_valid(), "{structure:?}: {:?}", report.violations);
            assert!(
                report.metrics.reward >= greedy.reward,
                "{structure:?}: {} < {}",
                report.metrics.reward,
                greedy.reward
            );
        }
    }

    #[test]
    fn local_moves_keep_every_task_keep_plans_feasible_and_only_shorten() {
        let mut moved = 0;
        for k in 0..12u64 {
            let structure = Structure::ALL[k as usize % 4];
            let instance =
                generate(&GeneratorConfig::new(structure, 30 + 10 * k as usize, 2 + k as usize % 3, 1.6), 17, k)
                    .unwrap();
            let greedy = rollout(&instance, EnvOptions::default(), &mut GreedyPolicy).unwrap();
            let mut solution = Solution::from_routes(&instance, greedy.plan.routes.clone());
            let length: f64 = solution.lengths.iter().sum();
            let mut before = solution.visited();
            let changed = solution.polish(&instance, &nearest_tasks(&instance, NEIGHBOURS), POLISH_PASSES);
            let mut after = solution.visited();
            before.sort_unstable();
            after.sort_unstable();
            assert_eq!(before, after, "{structure:?}: the same tasks stay visited");
            assert!(solution.is_feasible(&instance));
            let plan = Plan { instance: String::new(), routes: solution.routes.clone() };
            assert!(validate(&instance, &plan).is_valid());
            let shorter: f64 = solution.lengths.iter().sum();
            assert!(shorter <= length + 1e-12);
            assert_eq!(changed, shorter < length - 1e-12);
            moved += changed as usize;
        }
        assert!(moved > 0, "greedy routes leave something for the local moves to shorten");
    }

    #[test]
    fn two_opt_untangles_a_crossing_route_but_not_against_a_dependency() {
        let tasks = [(0.2, 0.2), (0.8, 0.8), (0.8, 0.2), (0.2, 0.8)]
            .iter()
            .map(|&(x, y)| crate::instance::Task { pos: glam::DVec2::new(x, y), reward: 1.0 })
            .collect::<Vec<_>>();
        let make = |dependencies: Vec<(usize, usize)>| {
            Instance::new(
                "cross",
                glam::DVec2::new(0.5, 0.0),
                tasks.clone(),
                dependencies,
                vec![crate::instance::Uav { range: 10.0 }],
            )
            .unwrap()
        };
        let free = make(vec![]);
        let mut solution = Solution::from_routes(&free, vec![vec![1, 2, 3, 4]]);
        let length = solution.lengths[0];
        assert!(solution.two_opt(&free, 0));
        assert!(solution.lengths[0] < length);
        // Task 2 needs task 3 before it in the rounds: every reversal that shortens the
        // route puts 3 after 2 or is blocked otherwise.
        let bound = make(vec![(2, 3)]);
        let mut solution = Solution::from_routes(&bound, vec![vec![1, 2, 3, 4]]);
        while solution.two_opt(&bound, 0) {}
        assert!(solution.is_feasible(&bound));
        assert!(solution.round(2) < solution.round(3));
    }

    /// Whatever the number of kept rounds, the kept part of the start is untouched (each
    /// route's first tasks, and a UAV that went home stays home), and the plan stays valid
    /// and never trails its start.
    #[test]
    fn a_search_after_kept_rounds_leaves_them_as_they_were() {
        let mut improved = 0;
        for k in 0..8u64 {
            let structure = Structure::ALL[k as usize % 4];
            let instance = generate(&GeneratorConfig::new(structure, 30 + 5 * k as usize, 3, 1.6), 23, k).unwrap();
            let start = rollout(&instance, EnvOptions::default(), &mut crate::policy::RandomPolicy::new(k)).unwrap();
            let longest = start.plan.routes.iter().map(Vec::len).max().unwrap();
            let options = SearchOptions { iterations: 150, seed: k, ..SearchOptions::default() };
            for kept in [0, 1, longest / 2, longest + 1] {
                let plan = improve_after(&instance, &start.plan, kept, &options, &mut |_| true);
                let report = validate(&instance, &plan);
                assert!(report.is_valid(), "{structure:?} kept {kept}: {:?}", report.violations);
                assert!(report.metrics.reward >= start.reward);
                for (before, after) in start.plan.routes.iter().zip(&plan.routes) {
                    let fixed = before.len().min(kept);
                    assert_eq!(before[..fixed], after[..fixed], "{structure:?} kept {kept}");
                    if before.len() < kept {
                        assert_eq!(
                            before, after,
                            "{structure:?} kept {kept}: a UAV home within the kept rounds stays home"
                        );
                    }
                }
                improved += (report.metrics.reward > start.reward) as usize;
            }
        }
        assert!(improved > 0, "the random policy's episodes leave the search something to complete");
    }

    #[test]
    fn search_is_deterministic_and_stops_when_asked() {
        let instance = generate(&GeneratorConfig::new(Structure::Mixed, 30, 2, 1.5), 2, 0).unwrap();
        let empty = Plan { instance: String::new(), routes: vec![vec![], vec![]] };
        let options = SearchOptions { iterations: 200, seed: 9, ..SearchOptions::default() };
        let a = improve(&instance, &empty, &options, &mut |_| true);
        let b = improve(&instance, &empty, &options, &mut |_| true);
        assert_eq!(a, b);
        let mut calls = 0;
        let stopped = improve(&instance, &empty, &options, &mut |_| {
            calls += 1;
            calls < 5
        });
        assert_eq!(calls, 5);
        assert!(validate(&instance, &stopped).is_valid());
    }

    /// The best reward the search reports never falls, the current one (which simulated
    /// annealing may lower) never exceeds it, and the plan returned has the last best.
    #[test]
    fn the_best_never_gets_worse_over_the_progress() {
        let instance = generate(&GeneratorConfig::new(Structure::LongChain, 40, 3, 1.6), 4, 0).unwrap();
        let empty = Plan { instance: String::new(), routes: vec![vec![]; 3] };
        let options = SearchOptions { iterations: 400, seed: 2, ..SearchOptions::default() };
        let mut reports = Vec::new();
        let plan = improve(&instance, &empty, &options, &mut |p| {
            reports.push((p.best_reward, p.current_reward));
            true
        });
        assert_eq!(reports.len(), 400);
        for pair in reports.windows(2) {
            assert!(pair[1].0 >= pair[0].0, "the best fell from {} to {}", pair[0].0, pair[1].0);
        }
        assert!(reports.iter().all(|&(best, current)| current <= best + 1e-12));
        assert!(
            reports.iter().any(|&(best, current)| current < best),
            "annealing never took a worse plan: the test sees nothing"
        );
        let reward = validate(&instance, &plan).metrics.reward;
        assert!(reward >= reports.last().unwrap().0 - 1e-12);
    }
}
