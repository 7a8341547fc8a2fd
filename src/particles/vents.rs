//! Vents and emission: a point vent, several vents, or a fissure (a line); the paper's
//! emission (N particles every K steps) or a steady particle rate. New particles are never
//! placed inside existing ones: a covered vent emits on top of the pile, or waits.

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
}

/// The highest level above the surface (in spacings) at which a covered vent still emits.
const MAX_LEVELS: usize = 40;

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
        }
    }

    /// Particles waiting for room at the vent.
    pub fn pending(&self) -> u64 {
        self.pending
    }

    /// True when every particle the schedule will ever emit has been emitted.
    pub fn finished(&self, time: f64) -> bool {
        time >= self.until && self.pending == 0
    }

    /// The vent sites, one per particle slot, in a fixed order: for a point vent the nodes of
    /// a square lattice at spacing `c` around it, nearest first; for a fissure the points
    /// along it at spacing `c`.
    fn sites(&self, c: f64, wanted: usize) -> Vec<[f64; 2]> {
        match &self.shape {
            VentShape::Points(points) => {
                let rings =
                    ((wanted as f64 / points.len().max(1) as f64).sqrt().ceil() as i64 + 1).max(1);
                let mut offsets: Vec<(i64, i64)> = (-rings..=rings)
                    .flat_map(|a| (-rings..=rings).map(move |b| (a, b)))
                    .collect();
                offsets.sort_by_key(|&(a, b)| (a * a + b * b, a, b));
                // Round-robin over vents: slot k goes to vent k % n, ring k / n.
                let mut out = Vec::new();
                for (a, b) in offsets {
                    for p in points {
                        out.push([p[0] + a as f64 * c, p[1] + b as f64 * c]);
                    }
                }
                out
            }
            VentShape::Fissure(a, b) => {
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
        }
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
        let sites = self.sites(c, self.pending as usize);
        // Existing particles near the vent, once per call.
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for s in &sites {
            for k in 0..2 {
                lo[k] = lo[k].min(s[k] - c);
                hi[k] = hi[k].max(s[k] + c);
            }
        }
        let mut near = sim.positions_in_box(lo, hi);
        let min_d2 = (0.9 * c) * (0.9 * c);
        let free = |near: &[[f64; 3]], q: [f64; 3]| {
            near.iter()
                .all(|p| (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f64>() >= min_d2)
        };
        let mut placed = 0;
        let n_sites = sites.len() as u64;
        let mut tried = 0;
        while self.pending > 0 && tried < n_sites {
            let s = sites[(self.cursor % n_sites) as usize];
            self.cursor += 1;
            tried += 1;
            let Some(h) = sim.ground.surface(s[0], s[1]) else {
                continue;
            };
            // Clear of the ground particles too, not only of the surface straight below.
            let base = sim.ground.clear_height(s[0], s[1], h + 0.9 * c, 0.9 * c);
            let spot = (0..MAX_LEVELS)
                .map(|level| [s[0], s[1], base + level as f64 * c])
                .find(|&q| free(&near, q));
            if let Some(q) = spot {
                sim.add_particle(q, self.temperature, self.next_id);
                near.push(q);
                self.next_id += 1;
                self.pending -= 1;
                self.emitted += 1;
                placed += 1;
                tried = 0;
            }
        }
        placed
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::particles::ground::GroundModel;
    use crate::particles::{ModelParams, SolidParams, TimeStep};
    use crate::terrain::synthetic;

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
        let mut e = Emitter::new(
            VentShape::Points(vec![[30.0, 30.0]]),
            Schedule::Bursts {
                per_burst: 25,
                interval: 1000.0,
            },
            1000.0,
            1000.0,
            0,
        );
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
