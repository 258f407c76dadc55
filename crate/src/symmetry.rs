//! The 8 symmetries of the unit square. Each preserves every distance, so a plan for an
//! instance under a symmetry is a plan for the instance itself: best-of-N inference and the
//! shared baseline decode every view of an instance.

use glam::DVec2;

use crate::instance::{Instance, Task};

/// How many symmetries the unit square has: [`symmetry`]'s `k` counts them modulo this.
pub const SYMMETRIES: usize = 8;

/// The 8 symmetries of the unit square (rotations and reflections about its centre); each
/// preserves every distance, so a plan for a transformed instance is a plan for the
/// original.
pub fn symmetry(point: DVec2, k: usize) -> DVec2 {
    let (x, y) = (point.x, point.y);
    let p = match k % SYMMETRIES {
        0 => (x, y),
        1 => (1.0 - y, x),
        2 => (1.0 - x, 1.0 - y),
        3 => (y, 1.0 - x),
        4 => (1.0 - x, y),
        5 => (y, x),
        6 => (x, 1.0 - y),
        _ => (1.0 - y, 1.0 - x),
    };
    DVec2::new(p.0, p.1)
}

/// The instance under symmetry `k` of [`symmetry`].
pub fn transformed(instance: &Instance, k: usize) -> Instance {
    let tasks = instance.tasks().iter().map(|t| Task { pos: symmetry(t.pos, k), reward: t.reward }).collect();
    Instance::new(
        instance.name(),
        symmetry(instance.base(), k),
        tasks,
        instance.dependencies().to_vec(),
        instance.uavs().to_vec(),
    )
    .expect("a symmetry of a valid instance is valid")
}
