//! Vents and emission: a point vent, several vents, or a fissure (a line); the paper's
//! emission (N particles every K steps) or a steady particle rate. New particles are never
//! placed inside existing ones or inside the ground particles: a point vent fills its disc
//! of lattice nodes from below, a covered vent emits on top of the pile, or waits.
//!
//! Reads the simulation's particles and ground; writes new fluid particles (model units).

use crate::particles::stepper::Simulation;

/// Where lava comes out, in model coordinates.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum VentShape {
    /// One or more point vents.
    Points(Vec<[f64; 2]>),
    /// A fissure between two points.
    Fissure([f64; 2], [f64; 2]),
}

/// How much lava comes out when.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Schedule {
    /// `per_burst` particles every `interval` model time units (the paper: 25 every 250).
    Bursts { per_burst: u32, interval: f64 },
    /// A steady rate, particles per model time unit.
    Rate(f64),
    /// Piecewise-constant rates (particles per model time unit), each for `interval` model
    /// time units from t = 0; nothing after the last.
    Rates { rates: Vec<f64>, interval: f64 },
}

/// An emitter: a vent shape, a schedule, the lava temperature and when emission stops.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Emitter {
    pub shape: VentShape,
    pub schedule: Schedule,
    pub temperature: f64,
    /// Model time at which emission stops.
    pub until: f64,
    pending: u64,
    next_burst: f64,
    accumulated: f64,
    pub emitted: u64,
    next_id: u64,
    cursor: u64,
    /// A point vent's radius, model lengths (default: [`DEFAULT_VENT_RADIUS`] c).
    pub radius: Option<f64>,
}

/// The highest level above the surface (in spacings) at which a covered vent still emits.
const MAX_LEVELS: usize = 40;

/// A point vent's default radius, in particle spacings: 2 sqrt 2, the 5 x 5 lattice nodes
/// around the vent (one burst of the paper's 25 particles in one layer).
pub const DEFAULT_VENT_RADIUS: f64 = 2.0 * std::f64::consts::SQRT_2;

impl Emitter {
    pub fn new(
        shape: VentShape,
        schedule: Schedule,
        temperature: f64,
        until: f64,
        first_id: u64,
    ) -> Self {
        Emitter {
            shape,
            schedule,
            temperature,
            until,
            pending: 0,
            next_burst: 0.0,
            accumulated: 0.0,
            emitted: 0,
            next_id: first_id,
            cursor: 0,
            radius: None,
        }
    }

    /// The emitter with point vents of radius `r` model lengths: the lattice nodes within
    /// `r` of each (at least the vent's own).
    pub fn with_radius(mut self, r: f64) -> Self {
        self.radius = Some(r);
        self
    }

    /// Particles waiting for room at the vent.
    pub fn pending(&self) -> u64 {
        self.pending
    }

    /// True when every particle the schedule will ever emit has been emitted.
    pub fn finished(&self, time: f64) -> bool {
        time >= self.until && self.pending == 0
    }

    /// The nodes of a point vent: the nodes of a square lattice at spacing `c` within
    /// `radius` of `p` (the vent's own at least), nearest first, ties in a fixed order.
    fn vent_nodes(p: [f64; 2], c: f64, radius: f64) -> Vec<[f64; 2]> {
        // In spacings, with a margin far above rounding: 2 sqrt 2 takes the node (2, 2).
        let r = radius / c * (1.0 + 1e-9);
        let rings = r.floor().clamp(0.0, 1e4) as i64;
        let mut offsets: Vec<(i64, i64)> = (-rings..=rings)
            .flat_map(|a| (-rings..=rings).map(move |b| (a, b)))
            .filter(|&(a, b)| ((a * a + b * b) as f64) <= r * r)
            .collect();
        offsets.sort_by_key(|&(a, b)| (a * a + b * b, a, b));
        offsets
            .into_iter()
            .map(|(a, b)| [p[0] + a as f64 * c, p[1] + b as f64 * c])
            .collect()
    }

    /// The points along a fissure at spacing `c`, from one end to the other.
    fn fissure_sites(a: [f64; 2], b: [f64; 2], c: f64) -> Vec<[f64; 2]> {
        let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        let n = (len / c).floor() as usize + 1;
        (0..n)
            .map(|k| {
                let f = if n > 1 {
                    k as f64 / (n - 1) as f64
                } else {
                    0.5
                };
                [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])]
            })
            .collect()
    }

    /// Adds what the schedule owes up to `sim.time + dt` and places as much of it as fits.
    /// Returns the number of particles placed.
    pub fn emit(&mut self, sim: &mut Simulation, dt: f64) -> u64 {
        let t = sim.time;
        if t < self.until {
            let step = dt.min(self.until - t);
            let owed = match &self.schedule {
                Schedule::Bursts {
                    per_burst,
                    interval,
                } => {
                    while self.next_burst <= t && self.next_burst < self.until {
                        self.pending += *per_burst as u64;
                        self.next_burst += interval.max(1e-9);
                    }
                    0.0
                }
                Schedule::Rate(rate) => rate * step,
                Schedule::Rates { rates, interval } => {
                    // The exact integral of the piecewise rate over [t, t + step].
                    let (a, b) = (t, t + step);
                    let iv = interval.max(1e-9);
                    let mut sum = 0.0;
                    let mut k = (a / iv).floor().max(0.0) as usize;
                    while k < rates.len() && (k as f64) * iv < b {
                        let lo = a.max(k as f64 * iv);
                        let hi = b.min((k + 1) as f64 * iv);
                        sum += rates[k] * (hi - lo).max(0.0);
                        k += 1;
                    }
                    sum
                }
            };
            if owed > 0.0 {
                self.accumulated += owed;
                // A sum of step integrals that should be a whole number may fall 1 ulp short.
                let whole = (self.accumulated + 1e-9).floor();
                self.pending += whole as u64;
                self.accumulated -= whole;
            }
        }
        if self.pending == 0 {
            return 0;
        }
        let c = sim.params.c;
        let placed = match self.shape.clone() {
            VentShape::Points(points) => self.place_at_vents(sim, &points, c),
            VentShape::Fissure(a, b) => self.place_along(sim, &Self::fissure_sites(a, b, c), c),
        };
        self.pending -= placed;
        self.emitted += placed;
        placed
    }

    /// Point vents, in turn (particle k to vent k mod n, or the next one with room): each
    /// particle takes the lowest free spot over its vent's nodes (the nearest first among
    /// equals), so the lava wells up and fills the vent from below, layer by layer.
    fn place_at_vents(&mut self, sim: &mut Simulation, points: &[[f64; 2]], c: f64) -> u64 {
        let radius = self.radius.unwrap_or(DEFAULT_VENT_RADIUS * c);
        let mut vents: Vec<VentColumns> = points
            .iter()
            .map(|&p| VentColumns::new(sim, &Self::vent_nodes(p, c, radius), c))
            .collect();
        let mut placed = 0;
        let n = vents.len().max(1) as u64;
        'particles: while placed < self.pending {
            for turn in 0..n {
                let k = ((self.cursor + turn) % n) as usize;
                if let Some(q) = vents[k].take_lowest(c) {
                    // Vents closer than a few c share nodes.
                    for (w, other) in vents.iter_mut().enumerate() {
                        if w != k {
                            other.note(q, c);
                        }
                    }
                    sim.add_particle(q, self.temperature, self.next_id);
                    self.next_id += 1;
                    self.cursor += turn + 1;
                    placed += 1;
                    continue 'particles;
                }
            }
            break;
        }
        placed
    }

    /// A fissure: its sites in turn, each particle at the lowest free spot of the next site
    /// with room, so that lava comes out all along the line.
    fn place_along(&mut self, sim: &mut Simulation, sites: &[[f64; 2]], c: f64) -> u64 {
        let mut columns = VentColumns::new(sim, sites, c);
        let n_sites = sites.len() as u64;
        let (mut placed, mut tried) = (0, 0);
        while placed < self.pending && tried < n_sites {
            let k = (self.cursor % n_sites) as usize;
            self.cursor += 1;
            tried += 1;
            if let Some(q) = columns.take(k, c) {
                sim.add_particle(q, self.temperature, self.next_id);
                self.next_id += 1;
                placed += 1;
                tried = 0;
            }
        }
        placed
    }
}

/// The free spots over a vent's sites: per site the lowest height clear of the ground
/// particles (0.9 c, [`GroundModel::clear_height`](crate::particles::ground::GroundModel::clear_height)),
/// the lava particles whose horizontal distance to it is under 0.9 c (the only ones that
/// can be within 0.9 c of a spot over it), and the lowest spot 0, 1, .. [`MAX_LEVELS`] - 1
/// spacings above the base that is 0.9 c from all of them.
struct VentColumns {
    sites: Vec<[f64; 2]>,
    /// None where the site is off the DEM or over nodata.
    base: Vec<Option<f64>>,
    column: Vec<Vec<[f64; 3]>>,
    spot: Vec<Option<f64>>,
}

impl VentColumns {
    fn new(sim: &mut Simulation, sites: &[[f64; 2]], c: f64) -> Self {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for s in sites {
            for k in 0..2 {
                lo[k] = lo[k].min(s[k] - c);
                hi[k] = hi[k].max(s[k] + c);
            }
        }
        let near = sim.positions_in_box(lo, hi);
        let reach2 = (0.9 * c) * (0.9 * c);
        let column: Vec<Vec<[f64; 3]>> = sites
            .iter()
            .map(|s| {
                near.iter()
                    .filter(|p| (p[0] - s[0]).powi(2) + (p[1] - s[1]).powi(2) < reach2)
                    .copied()
                    .collect()
            })
            .collect();
        let base: Vec<Option<f64>> = sites
            .iter()
            .map(|s| {
                let h = sim.ground.surface(s[0], s[1])?;
                // Clear of the ground particles too, not only of the surface straight below.
                Some(sim.ground.clear_height(s[0], s[1], h + 0.9 * c, 0.9 * c))
            })
            .collect();
        let mut v = VentColumns {
            sites: sites.to_vec(),
            base,
            column,
            spot: vec![None; sites.len()],
        };
        for k in 0..sites.len() {
            v.spot[k] = v.lowest_spot(k, c);
        }
        v
    }

    fn lowest_spot(&self, k: usize, c: f64) -> Option<f64> {
        let base = self.base[k]?;
        let s = self.sites[k];
        let min_d2 = (0.9 * c) * (0.9 * c);
        (0..MAX_LEVELS)
            .map(|level| base + level as f64 * c)
            .find(|&z| {
                self.column[k].iter().all(|p| {
                    (p[0] - s[0]).powi(2) + (p[1] - s[1]).powi(2) + (p[2] - z).powi(2) >= min_d2
                })
            })
    }

    /// Takes the free spot over site `k`, if it has one.
    fn take(&mut self, k: usize, c: f64) -> Option<[f64; 3]> {
        let z = self.spot[k]?;
        let q = [self.sites[k][0], self.sites[k][1], z];
        // Sites are c apart: a particle over one is 0.9 c or more from the others' columns.
        self.column[k].push(q);
        self.spot[k] = self.lowest_spot(k, c);
        Some(q)
    }

    /// Takes account of a particle placed by another vent.
    fn note(&mut self, q: [f64; 3], c: f64) {
        let reach2 = (0.9 * c) * (0.9 * c);
        for k in 0..self.sites.len() {
            let s = self.sites[k];
            if (q[0] - s[0]).powi(2) + (q[1] - s[1]).powi(2) < reach2 {
                self.column[k].push(q);
                self.spot[k] = self.lowest_spot(k, c);
            }
        }
    }

    /// Takes the lowest free spot over all sites (the first site among equals).
    fn take_lowest(&mut self, c: f64) -> Option<[f64; 3]> {
        let mut best: Option<(usize, f64)> = None;
        for (k, z) in self.spot.iter().enumerate() {
            if let Some(z) = *z
                && best.is_none_or(|(_, b)| z < b)
            {
                best = Some((k, z));
            }
        }
        self.take(best?.0, c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::particles::ground::GroundModel;
    use crate::particles::{ModelParams, SolidParams, TimeStep};
    use crate::terrain::synthetic;

    /// A point vent at `v` erupting `per_burst` particles at 1000 every `interval` units.
    fn bursts_at(v: [f64; 2], per_burst: u32, interval: f64) -> Emitter {
        Emitter::new(
            VentShape::Points(vec![v]),
            Schedule::Bursts {
                per_burst,
                interval,
            },
            1000.0,
            1000.0,
            0,
        )
    }

    fn sim() -> Simulation {
        let p = ModelParams::paper();
        let g = GroundModel::new(
            synthetic::plane(60, 1.0, 0.0).expect("dem"),
            1.0,
            p.ground.spacing,
        );
        Simulation::new(p, SolidParams::default(), g, TimeStep::Auto)
    }

    #[test]
    fn several_vents_share_a_burst_round_robin() {
        let mut s = sim();
        let shape = VentShape::Points(vec![[10.0, 10.0], [40.0, 40.0]]);
        let mut e = Emitter::new(
            shape,
            Schedule::Bursts {
                per_burst: 10,
                interval: 100.0,
            },
            900.0,
            1000.0,
            0,
        );
        assert_eq!(e.emit(&mut s, 0.1), 10);
        let near = |v: [f64; 2]| {
            s.particles()
                .pos
                .iter()
                .filter(|p| (p[0] - v[0]).abs() < 5.0 && (p[1] - v[1]).abs() < 5.0)
                .count()
        };
        assert_eq!((near([10.0, 10.0]), near([40.0, 40.0])), (5, 5));
        assert!(s.particles().temp.iter().all(|&t| t == 900.0));
    }

    #[test]
    fn a_rate_schedule_emits_the_integral_of_its_rates() {
        // 0.2 particles per unit for 50 units, none for 50, 0.1 for 50: 10, 0, 5.
        let mut s = sim();
        let mut e = Emitter::new(
            VentShape::Fissure([5.0, 30.0], [55.0, 30.0]),
            Schedule::Rates {
                rates: vec![0.2, 0.0, 0.1],
                interval: 50.0,
            },
            1000.0,
            1000.0,
            0,
        );
        let mut at = Vec::new();
        let dt = 0.3;
        while s.time < 200.0 {
            e.emit(&mut s, dt);
            s.time += dt;
            for mark in [50.0, 100.0, 150.0, 200.0] {
                if (s.time - mark).abs() < dt / 2.0 {
                    at.push(e.emitted);
                }
            }
        }
        assert_eq!(at, vec![10, 10, 15, 15]);
    }

    #[test]
    fn a_fissure_emits_along_its_line() {
        let mut s = sim();
        let shape = VentShape::Fissure([10.0, 30.0], [30.0, 30.0]);
        let mut e = Emitter::new(
            shape,
            Schedule::Bursts {
                per_burst: 21,
                interval: 100.0,
            },
            1000.0,
            1000.0,
            0,
        );
        assert_eq!(e.emit(&mut s, 0.1), 21);
        let xs: Vec<f64> = s.particles().pos.iter().map(|p| p[0]).collect();
        assert!(
            s.particles().pos.iter().all(|p| p[1] == 30.0),
            "on the line"
        );
        assert_eq!(xs.iter().cloned().fold(f64::INFINITY, f64::min), 10.0);
        assert_eq!(xs.iter().cloned().fold(0.0, f64::max), 30.0);
    }

    /// Seven bursts of 25 into a point vent on flat ground, with no time for the lava to
    /// move: every particle is over one of the 5 x 5 nodes around the vent (within 2 sqrt 2 c),
    /// seven deep, each layer full before the next starts. (Until 2026-12-20 a persistent
    /// cursor spread the bursts over all 169 nodes of a 13 x 13 square, 8.5 c to its corners:
    /// square deposits on flat ground.)
    #[test]
    fn a_point_vent_fills_its_disc_from_below() {
        let mut s = sim();
        let mut e = bursts_at([30.0, 30.0], 25, 10.0);
        for burst in 0..7 {
            s.time = burst as f64 * 10.0;
            assert_eq!(e.emit(&mut s, 0.1), 25, "burst {burst}");
            let levels: Vec<i64> = s
                .particles()
                .pos
                .iter()
                .map(|p| ((p[2] - 0.9) / 1.0).round() as i64)
                .collect();
            for level in 0..=burst {
                let n = levels.iter().filter(|&&l| l == level).count();
                assert_eq!(n, 25, "burst {burst}: {n} particles at level {level}");
            }
        }
        let farthest = s
            .particles()
            .pos
            .iter()
            .map(|p| ((p[0] - 30.0).powi(2) + (p[1] - 30.0).powi(2)).sqrt())
            .fold(0.0, f64::max);
        assert!(
            (farthest - 8f64.sqrt()).abs() < 1e-9,
            "farthest {farthest} from the vent"
        );
    }

    /// A vent of radius 4.5 c takes the 69 nodes within 4.5 c (a 21-particle burst, one
    /// layer, lies on the 21 nearest: within sqrt 5 c), and a radius under c the vent's own node
    /// only (each particle on top of the last).
    #[test]
    fn a_vent_radius_sets_its_nodes() {
        let nodes = Emitter::vent_nodes([10.0, 20.0], 1.0, 4.5);
        assert_eq!(nodes.len(), 69);
        assert!(
            nodes
                .iter()
                .all(|p| (p[0] - 10.0).hypot(p[1] - 20.0) <= 4.5)
        );
        assert_eq!(
            Emitter::vent_nodes([10.0, 20.0], 2.0, 1.5),
            vec![[10.0, 20.0]]
        );
        let emit = |radius: f64| {
            let mut s = sim();
            let mut e = bursts_at([30.0, 30.0], 21, 10.0).with_radius(radius);
            assert_eq!(e.emit(&mut s, 0.1), 21);
            s.particles().pos.clone()
        };
        let wide = emit(4.5);
        let far = |pos: &[[f64; 3]]| {
            pos.iter()
                .map(|p| (p[0] - 30.0).hypot(p[1] - 30.0))
                .fold(0.0, f64::max)
        };
        assert_eq!(far(&wide), 5f64.sqrt());
        assert!(wide.iter().all(|p| (p[2] - 0.9).abs() < 1e-12), "one layer");
        let narrow = emit(0.5);
        assert_eq!(far(&narrow), 0.0);
        let mut z: Vec<f64> = narrow.iter().map(|p| p[2]).collect();
        z.sort_by(f64::total_cmp);
        assert!((z[20] - (0.9 + 20.0)).abs() < 1e-9, "a column of 21: {z:?}");
    }

    /// A burst on a 45-degree slope: every particle starts at least 0.9 c from every ground
    /// particle (0.9 c above the surface straight below starts it 0.64 c from the slope), so
    /// none is shot off. The same 25 sites at 0.9 c above the surface, as emission placed
    /// them before, launch lava at several times the speed.
    #[test]
    fn lava_emitted_on_a_steep_slope_starts_outside_the_ground() {
        let new_sim = || {
            let p = ModelParams::paper();
            let dem = synthetic::incline(60, 1.0, 45.0).expect("dem");
            let g = GroundModel::new(dem, 1.0, p.ground.spacing);
            Simulation::new(p, SolidParams::default(), g, TimeStep::Fixed(0.1))
        };
        let run = |s: &mut Simulation| {
            let mut fastest: f64 = 0.0;
            for _ in 0..100 {
                s.step();
                for v in &s.particles().vel {
                    fastest = fastest.max((v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt());
                }
            }
            fastest
        };
        let mut s = new_sim();
        let mut e = bursts_at([30.0, 30.0], 25, 1000.0);
        assert_eq!(e.emit(&mut s, 0.1), 25);
        let starts = s.particles().pos.clone();
        for q in &starts {
            s.ground.ensure_tiles(std::iter::once(q), 1.0);
            let mut nearest = f64::INFINITY;
            s.ground
                .for_each_within(q, 1.0, |_, r2| nearest = nearest.min(r2.sqrt()));
            assert!(nearest >= 0.9 - 1e-6, "{q:?}: {nearest} from the ground");
        }
        let clear = run(&mut s);

        let mut old = new_sim();
        for (k, q) in starts.iter().enumerate() {
            let h = old.ground.surface(q[0], q[1]).expect("on the DEM");
            old.add_particle([q[0], q[1], h + 0.9], 1000.0, k as u64);
        }
        let inside = run(&mut old);
        eprintln!("fastest in 10 time units: {clear:.4} clear of the ground, {inside:.4} inside");
        assert!(
            inside > 3.0 * clear,
            "{inside} from inside the ground, {clear} from clear of it"
        );
    }

    #[test]
    fn a_rate_accumulates_whole_particles_and_stops_at_until() {
        let mut s = sim();
        let mut e = Emitter::new(
            VentShape::Points(vec![[30.0, 30.0]]),
            Schedule::Rate(0.5),
            1000.0,
            10.0,
            0,
        );
        for _ in 0..40 {
            let dt = 0.5;
            e.emit(&mut s, dt);
            s.time += dt;
        }
        assert_eq!(e.emitted, 5, "0.5 per unit for 10 units");
        assert!(e.finished(s.time));
    }
}
