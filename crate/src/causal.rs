//! The causal extension of section IV.B.a: multi-hop dependency channels.
//!
//! From the dependency matrix `D` over all `m + 1` nodes (the base takes no part) this
//! builds the `r`-hop reachability `R^(r) = 1[D^r > 0]` and the mutually exclusive
//! shortest-path channels of equation (2):
//!
//! `E_1 = D`, `E_r = R^(r) AND NOT (E_1 OR ... OR E_{r-1})` for `r > 1`,
//!
//! so that `(E_r)_ij = 1` exactly when the shortest dependency path from `i` to `j` has `r`
//! hops. Equation (3) row-normalizes each `E_r` by its out-degree into the successor
//! operator `Ẽ_r`; its transpose `Ẽ_rᵀ` is the predecessor operator.

use crate::instance::Instance;

/// A square boolean matrix stored as rows of 64-bit words.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BitMatrix {
    size: usize,
    words_per_row: usize,
    words: Vec<u64>,
}

impl BitMatrix {
    /// The all-false `size x size` matrix.
    pub fn zeros(size: usize) -> Self {
        let words_per_row = size.div_ceil(64);
        Self { size, words_per_row, words: vec![0; size * words_per_row] }
    }

    /// The dependency matrix `D` of an instance over its `m + 1` nodes.
    pub fn dependency(instance: &Instance) -> Self {
        let mut d = Self::zeros(instance.num_nodes());
        for &(i, j) in instance.dependencies() {
            d.set(i, j);
        }
        d
    }

    /// The dependency matrix restricted to the nodes marked visible: dependencies that
    /// touch a hidden node are left out.
    pub fn dependency_among(instance: &Instance, visible: &[bool]) -> Self {
        let mut d = Self::zeros(instance.num_nodes());
        for &(i, j) in instance.dependencies() {
            if visible[i] && visible[j] {
                d.set(i, j);
            }
        }
        d
    }

    /// Number of rows (and columns).
    pub fn size(&self) -> usize {
        self.size
    }

    /// Entry `(i, j)`.
    pub fn get(&self, i: usize, j: usize) -> bool {
        self.words[i * self.words_per_row + j / 64] >> (j % 64) & 1 == 1
    }

    /// Sets entry `(i, j)` to true.
    pub fn set(&mut self, i: usize, j: usize) {
        self.words[i * self.words_per_row + j / 64] |= 1 << (j % 64);
    }

    fn row(&self, i: usize) -> &[u64] {
        &self.words[i * self.words_per_row..(i + 1) * self.words_per_row]
    }

    /// The columns set in row `i`, in increasing order.
    pub fn row_ones(&self, i: usize) -> impl Iterator<Item = usize> + '_ {
        self.row(i).iter().enumerate().flat_map(|(w, &word)| {
            let mut bits = word;
            std::iter::from_fn(move || {
                if bits == 0 {
                    None
                } else {
                    let b = bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    Some(w * 64 + b)
                }
            })
        })
    }

    /// Number of true entries in row `i`.
    pub fn row_count(&self, i: usize) -> usize {
        self.row(i).iter().map(|w| w.count_ones() as usize).sum()
    }

    /// Number of true entries.
    pub fn count(&self) -> usize {
        self.words.iter().map(|w| w.count_ones() as usize).sum()
    }

    /// The boolean product `1[(self * other) > 0]`.
    pub fn boolean_product(&self, other: &BitMatrix) -> BitMatrix {
        assert_eq!(self.size, other.size, "boolean_product needs matrices of one size");
        let mut out = BitMatrix::zeros(self.size);
        for i in 0..self.size {
            let start = i * self.words_per_row;
            for k in self.row_ones(i) {
                for (w, &word) in other.row(k).iter().enumerate() {
                    out.words[start + w] |= word;
                }
            }
        }
        out
    }

    /// `self AND NOT other`, entry by entry.
    pub fn and_not(&self, other: &BitMatrix) -> BitMatrix {
        let words = self.words.iter().zip(&other.words).map(|(a, b)| a & !b).collect();
        BitMatrix { words, ..self.clone() }
    }

    /// `self OR other`, entry by entry.
    pub fn or(&self, other: &BitMatrix) -> BitMatrix {
        let words = self.words.iter().zip(&other.words).map(|(a, b)| a | b).collect();
        BitMatrix { words, ..self.clone() }
    }
}

/// The causal channels `E_1..E_R` of an instance and their normalized operators.
#[derive(Debug, Clone, PartialEq)]
pub struct CausalChannels {
    hops: Vec<BitMatrix>,
}

impl CausalChannels {
    /// Builds `E_1..E_R` for `max_hops = R` (at least 1) following equation (2).
    pub fn new(instance: &Instance, max_hops: usize) -> Self {
        Self::from_dependency(&BitMatrix::dependency(instance), max_hops)
    }

    /// Builds the channels from a dependency matrix.
    pub fn from_dependency(d: &BitMatrix, max_hops: usize) -> Self {
        let mut hops = Vec::with_capacity(max_hops);
        let mut reach = d.clone();
        let mut covered = BitMatrix::zeros(d.size());
        for r in 1..=max_hops.max(1) {
            if r > 1 {
                reach = reach.boolean_product(d);
            }
            let exact = reach.and_not(&covered);
            covered = covered.or(&exact);
            hops.push(exact);
        }
        Self { hops }
    }

    /// `R`, the number of channels per direction.
    pub fn max_hops(&self) -> usize {
        self.hops.len()
    }

    /// Number of nodes `m + 1`.
    pub fn size(&self) -> usize {
        self.hops[0].size()
    }

    /// `E_r` for `r` in `1..=R`.
    pub fn exact(&self, r: usize) -> &BitMatrix {
        &self.hops[r - 1]
    }

    /// `Ẽ_r` (equation 3) as a dense row-major `(m+1) x (m+1)` matrix: row `i` spreads
    /// weight `1 / deg_i` over the nodes whose shortest path from `i` has `r` hops.
    pub fn successor_operator(&self, r: usize) -> Vec<f32> {
        let e = self.exact(r);
        let n = e.size();
        let mut dense = vec![0.0f32; n * n];
        for i in 0..n {
            let degree = e.row_count(i);
            if degree > 0 {
                let weight = 1.0 / degree as f32;
                for j in e.row_ones(i) {
                    dense[i * n + j] = weight;
                }
            }
        }
        dense
    }

    /// `Ẽ_rᵀ`, the predecessor operator, as a dense row-major matrix.
    pub fn predecessor_operator(&self, r: usize) -> Vec<f32> {
        let n = self.size();
        let forward = self.successor_operator(r);
        let mut dense = vec![0.0f32; n * n];
        for i in 0..n {
            for j in 0..n {
                dense[j * n + i] = forward[i * n + j];
            }
        }
        dense
    }
}

/// The `r`-hop reachability `R^(r) = 1[D^r > 0]`: a path of exactly `r` hops exists.
pub fn reachability(instance: &Instance, r: usize) -> BitMatrix {
    let d = BitMatrix::dependency(instance);
    let mut reach = d.clone();
    for _ in 1..r {
        reach = reach.boolean_product(&d);
    }
    reach
}

/// Nodes in a topological order of the dependencies (Kahn's algorithm, smallest first).
pub fn topological_order(instance: &Instance) -> Vec<usize> {
    let n = instance.num_nodes();
    let mut missing: Vec<usize> = (0..n).map(|j| instance.prerequisites(j).len()).collect();
    let mut ready: std::collections::BinaryHeap<std::cmp::Reverse<usize>> =
        (0..n).filter(|&j| missing[j] == 0).map(std::cmp::Reverse).collect();
    let mut order = Vec::with_capacity(n);
    while let Some(std::cmp::Reverse(node)) = ready.pop() {
        order.push(node);
        for &next in instance.successors(node) {
            missing[next] -= 1;
            if missing[next] == 0 {
                ready.push(std::cmp::Reverse(next));
            }
        }
    }
    order
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::instance::{Task, Uav};
    use crate::rng::Rng;
    use glam::DVec2;

    fn instance_with(m: usize, deps: Vec<(usize, usize)>) -> Instance {
        let tasks = vec![Task { pos: DVec2::splat(0.5), reward: 1.0 }; m];
        Instance::new("t", DVec2::ZERO, tasks, deps, vec![Uav { range: 1.0 }]).unwrap()
    }

    /// Shortest path lengths from `source` by breadth-first search (None: unreachable).
    fn bfs(instance: &Instance, source: usize) -> Vec<Option<usize>> {
        let mut dist = vec![None; instance.num_nodes()];
        let mut queue = std::collections::VecDeque::new();
        for &s in instance.successors(source) {
            if dist[s].is_none() {
                dist[s] = Some(1);
                queue.push_back(s);
            }
        }
        while let Some(node) = queue.pop_front() {
            for &next in instance.successors(node) {
                if dist[next].is_none() {
                    dist[next] = Some(dist[node].unwrap() + 1);
                    queue.push_back(next);
                }
            }
        }
        dist
    }

    #[test]
    fn the_papers_example() {
        // T1 -> T3 -> T5, plus T2 -> T3 and T4 -> T5.
        let instance = instance_with(5, vec![(1, 3), (3, 5), (2, 3), (4, 5)]);
        let channels = CausalChannels::new(&instance, 3);
        assert!(channels.exact(1).get(1, 3));
        assert!(!channels.exact(1).get(1, 5));
        assert!(channels.exact(2).get(1, 5));
        assert!(channels.exact(2).get(2, 5));
        assert_eq!(channels.exact(3).count(), 0);
        let succ = channels.successor_operator(1);
        let n = instance.num_nodes();
        assert_eq!(succ[3 * n + 5], 1.0);
        let pred = channels.predecessor_operator(1);
        assert_eq!(pred[5 * n + 3], 1.0);
        assert_eq!(pred[3 * n + 1], 1.0);
    }

    #[test]
    fn channels_are_shortest_paths_by_bfs_on_random_dags() {
        let mut rng = Rng::seed_from(42);
        for _ in 0..200 {
            let m = rng.between(1, 60);
            let density = rng.uniform(0.0, 0.15);
            let mut deps = Vec::new();
            // Edges from a lower to a higher id (under a random relabelling) form a DAG.
            let mut label: Vec<usize> = (1..=m).collect();
            rng.shuffle(&mut label);
            for a in 0..m {
                for b in a + 1..m {
                    if rng.chance(density) {
                        deps.push((label[a], label[b]));
                    }
                }
            }
            let instance = instance_with(m, deps);
            let hops = rng.between(1, 5);
            let channels = CausalChannels::new(&instance, hops);
            for i in 0..instance.num_nodes() {
                let dist = bfs(&instance, i);
                for (j, d) in dist.iter().enumerate() {
                    for r in 1..=hops {
                        assert_eq!(channels.exact(r).get(i, j), *d == Some(r), "i={i} j={j} r={r} d={d:?}");
                    }
                }
            }
            // The channels are mutually exclusive and each lies within R^(r).
            for r in 1..=hops {
                let reach = reachability(&instance, r);
                assert_eq!(channels.exact(r).and_not(&reach).count(), 0);
                for q in 1..r {
                    assert_eq!(channels.exact(r).count(), channels.exact(r).and_not(channels.exact(q)).count());
                }
            }
            // Each non-empty row of a successor operator sums to one.
            let n = instance.num_nodes();
            let op = channels.successor_operator(1);
            for i in 0..n {
                let sum: f32 = op[i * n..(i + 1) * n].iter().sum();
                assert!(sum == 0.0 || (sum - 1.0).abs() < 1e-5);
            }
        }
    }

    #[test]
    fn topological_order_respects_every_dependency() {
        let instance = instance_with(6, vec![(6, 1), (1, 2), (5, 2), (2, 3)]);
        let order = topological_order(&instance);
        assert_eq!(order.len(), 7);
        let at = |node| order.iter().position(|&x| x == node).unwrap();
        for &(a, b) in instance.dependencies() {
            assert!(at(a) < at(b));
        }
    }
}
