//! Lava particles as parallel arrays (salva's layout): one `Vec` per property, same index.

use crate::particles::team::Team;
use serde::{Deserialize, Serialize};

/// Whether a particle integrates (fluid) or is frozen into the deposit (solid).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Phase {
    Fluid,
    Solid,
}

/// Lava particles, model units. Positions are relative to the DEM's lower-left corner.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Particles {
    pub pos: Vec<[f64; 3]>,
    pub vel: Vec<[f64; 3]>,
    pub temp: Vec<f64>,
    pub phase: Vec<Phase>,
    /// Consecutive steps the particle has been cold and slow (solidification counter).
    pub slow_steps: Vec<u32>,
    /// Exposed octants (0..=8) at the last step the particle was fluid (eq. 9's n).
    pub exposed: Vec<u8>,
    /// In contact with the ground at the last step it was fluid (eq. 10).
    pub contact: Vec<bool>,
    /// Stable identity: emission order.
    pub id: Vec<u64>,
}

/// Keeps the items of `v` whose flag in `keep` is true, in order (items past the end of
/// `keep` stay): what every parallel array does when particles are removed.
pub(crate) fn retain_flagged<T>(v: &mut Vec<T>, keep: &[bool]) {
    let mut k = keep.iter();
    v.retain(|_| *k.next().unwrap_or(&true));
}

impl Particles {
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Adds a fluid particle at rest.
    pub fn push(&mut self, pos: [f64; 3], temp: f64, id: u64) {
        self.pos.push(pos);
        self.vel.push([0.0; 3]);
        self.temp.push(temp);
        self.phase.push(Phase::Fluid);
        self.slow_steps.push(0);
        self.exposed.push(8);
        self.contact.push(false);
        self.id.push(id);
    }

    /// Appends particle `i` of `other`.
    pub fn push_from(&mut self, other: &Particles, i: usize) {
        self.pos.push(other.pos[i]);
        self.vel.push(other.vel[i]);
        self.temp.push(other.temp[i]);
        self.phase.push(other.phase[i]);
        self.slow_steps.push(other.slow_steps[i]);
        self.exposed.push(other.exposed[i]);
        self.contact.push(other.contact[i]);
        self.id.push(other.id[i]);
    }

    /// Appends all of `other`.
    pub fn append(&mut self, mut other: Particles) {
        self.pos.append(&mut other.pos);
        self.vel.append(&mut other.vel);
        self.temp.append(&mut other.temp);
        self.phase.append(&mut other.phase);
        self.slow_steps.append(&mut other.slow_steps);
        self.exposed.append(&mut other.exposed);
        self.contact.append(&mut other.contact);
        self.id.append(&mut other.id);
    }

    /// Keeps the particles for which `keep` is true, in order.
    pub fn retain(&mut self, keep: &[bool]) {
        retain_flagged(&mut self.pos, keep);
        retain_flagged(&mut self.vel, keep);
        retain_flagged(&mut self.temp, keep);
        retain_flagged(&mut self.phase, keep);
        retain_flagged(&mut self.slow_steps, keep);
        retain_flagged(&mut self.exposed, keep);
        retain_flagged(&mut self.contact, keep);
        retain_flagged(&mut self.id, keep);
    }

    /// Removes the particles for which `keep` is false and returns them, both in order.
    pub fn split_off_where(&mut self, keep: &[bool]) -> Particles {
        let mut out = Particles::default();
        for (i, k) in keep.iter().enumerate() {
            if !k {
                out.push_from(self, i);
            }
        }
        self.retain(keep);
        out
    }

    /// Reorders every array by `order` (new index k holds old index `order[k]`).
    pub fn permute(&mut self, order: &[u32]) {
        self.permute_on(order, &Team::new(1));
    }

    /// [`Particles::permute`], one array per task of `team` (the largest first).
    pub fn permute_on(&mut self, order: &[u32], team: &Team) {
        fn apply<T: Copy>(v: &mut Vec<T>, order: &[u32]) {
            let old = std::mem::take(v);
            v.extend(order.iter().map(|&i| old[i as usize]));
        }
        let tasks: Vec<Box<dyn FnOnce() + Send + '_>> = vec![
            Box::new(|| apply(&mut self.pos, order)),
            Box::new(|| apply(&mut self.vel, order)),
            Box::new(|| {
                apply(&mut self.temp, order);
                apply(&mut self.phase, order);
            }),
            Box::new(|| {
                apply(&mut self.id, order);
                apply(&mut self.slow_steps, order);
                apply(&mut self.exposed, order);
                apply(&mut self.contact, order);
            }),
        ];
        team.map_items(tasks, |_, task| task());
    }

    /// Number of solid particles.
    pub fn solid_count(&self) -> usize {
        self.phase.iter().filter(|&&p| p == Phase::Solid).count()
    }

    /// Total kinetic energy (mass `m` each).
    pub fn kinetic_energy(&self, m: f64) -> f64 {
        self.vel
            .iter()
            .map(|v| 0.5 * m * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]))
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The permutation on a team is the serial one, array by array.
    #[test]
    fn permuting_on_a_team_is_the_serial_permutation() {
        let mut p = Particles::default();
        for i in 0..1000u64 {
            p.push([i as f64, -(i as f64), 0.5], 3.0 * i as f64, 10 * i);
            p.vel[i as usize] = [0.25 * i as f64, 1.0, 2.0];
            p.slow_steps[i as usize] = i as u32 % 7;
            p.phase[i as usize] = if i % 3 == 0 {
                Phase::Solid
            } else {
                Phase::Fluid
            };
        }
        let order: Vec<u32> = (0..1000u32).map(|k| (k * 617) % 1000).collect();
        let (mut a, mut b) = (p.clone(), p);
        a.permute(&order);
        b.permute_on(&order, &Team::new(2));
        assert_eq!(a.pos, b.pos);
        assert_eq!(a.vel, b.vel);
        assert_eq!(a.temp, b.temp);
        assert_eq!(a.phase, b.phase);
        assert_eq!(a.slow_steps, b.slow_steps);
        assert_eq!(a.id, b.id);
        assert_eq!(a.id[1], 6170);
    }

    #[test]
    fn retain_and_permute_keep_arrays_parallel() {
        let mut p = Particles::default();
        for i in 0..4 {
            p.push([i as f64, 0.0, 0.0], 100.0 * i as f64, i);
        }
        p.permute(&[3, 1, 2, 0]);
        assert_eq!(p.id, vec![3, 1, 2, 0]);
        assert_eq!(p.pos[0][0], 3.0);
        assert_eq!(p.temp[0], 300.0);
        p.retain(&[true, false, true, false]);
        assert_eq!(p.id, vec![3, 2]);
        assert_eq!(p.temp, vec![300.0, 200.0]);
        assert_eq!(p.len(), 2);
    }
}
