//! The Verlet neighbour lists change when work is done, never what is computed: a state saved
//! between list rebuilds continues bit for bit, and the step is the same on 1 and 2 threads.

use lavascape::particles::block::{BlockSpec, hot_block};
use lavascape::particles::{PairKernel, Simulation};

fn block_with(kernel: PairKernel) -> Simulation {
    hot_block(BlockSpec {
        fluid: 3000,
        solid: 200,
        dem_size: None,
        kernel,
    })
    .expect("block")
}

fn block() -> Simulation {
    block_with(PairKernel::Exact)
}

/// `f` on a pool of `threads` workers.
fn on_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool")
        .install(f)
}

fn run(sim: &mut Simulation, steps: usize) {
    for _ in 0..steps {
        sim.step();
    }
}

/// Restores `snap` into a fresh block and runs it and `a` for `steps`: the two end alike.
fn continues_like(a: &mut Simulation, snap: lavascape::particles::SimState, steps: usize) {
    let mut b = block();
    b.restore(snap);
    run(a, steps);
    run(&mut b, steps);
    assert_eq!(a.particles(), b.particles(), "the resumed run diverged");
    assert_eq!(a.counters, b.counters);
}

#[test]
fn a_state_saved_between_list_rebuilds_continues_bit_for_bit() {
    let mut a = block();
    run(&mut a, 40);
    let snap = a.snapshot();
    assert!(
        snap.lists_built_at.is_some(),
        "the snapshot falls between rebuilds (else this test checks nothing)"
    );
    continues_like(&mut a, snap, 60);
    // The lists were reused: far fewer rebuilds than steps.
    assert!(
        a.counters.list_builds < 60,
        "{} rebuilds in 103 steps",
        a.counters.list_builds
    );
}

/// A particle carried off the DEM leaves the lists instead of forcing a rebuild, and a state
/// saved just after it (whose particles are then out of the cell order of a grid over them)
/// continues bit for bit.
#[test]
fn a_particle_lost_off_the_grid_keeps_the_lists_and_resumes_bit_for_bit() {
    use lavascape::particles::neighbours::CellGrid;
    let mut a = block();
    // The DEM's west edge, on the line of the block's first row.
    let y = a
        .particles()
        .pos
        .iter()
        .map(|p| p[1])
        .fold(f64::INFINITY, f64::min);
    let mut x = 20.0;
    while a.ground.surface(x - 0.25, y).is_some() {
        x -= 0.25;
    }
    // A particle just inside it, a little lower than the block and south of it (so that it
    // sets the grid's origin on every axis), moving out faster than the speed cap (half a
    // spacing per step), so it leaves in its first step.
    let z = a.ground.surface(x, y).expect("inside the DEM") + 0.5;
    a.add_particle([x + 0.1, y - 0.7, z], 1000.0, 9_999_999);
    let last = a.particles().len() - 1;
    a.particles_mut().vel[last] = [-5.0, 0.0, 0.0];
    let builds = a.counters.list_builds;
    a.step();
    assert_eq!(a.counters.lost, 1, "the particle left the grid");
    assert_eq!(
        a.counters.list_builds,
        builds + 1,
        "one rebuild: for the added particle"
    );
    let snap = a.snapshot();
    let (at, _) = snap
        .lists_built_at
        .clone()
        .expect("the lists outlived the loss");
    // The lost particle set the grid's origin: a grid over the rest sorts them differently,
    // so the resumed lists come from the any-order build.
    let (_, order) = CellGrid::build(&at, 1.5 + 0.3);
    assert!(order.iter().enumerate().any(|(k, &i)| k != i as usize));
    continues_like(&mut a, snap, 60);
}

#[test]
fn steps_are_identical_on_one_and_two_threads() {
    for kernel in [PairKernel::Exact, PairKernel::Fast] {
        let go = |threads: usize| {
            on_threads(threads, || {
                let mut s = block_with(kernel);
                run(&mut s, 80);
                s.particles().clone()
            })
        };
        assert_eq!(go(1), go(2), "{kernel:?}");
    }
}

/// The block with its solid bed set aside as dormant after the first rebuild.
fn block_with_dormant_bed() -> Simulation {
    let mut s = block();
    s.dormant_batch = 64;
    // A probe particle far from everything marks the lists dirty.
    s.add_particle([5.0, 5.0, 3.0], 1000.0, 1_000_000);
    s.step();
    s
}

#[test]
fn solid_lava_out_of_reach_goes_dormant_and_comes_back_under_new_lava() {
    let mut s = block_with_dormant_bed();
    assert_eq!(
        s.dormant_count(),
        200,
        "the whole bed is out of the lava's reach"
    );
    let total = s.len();
    // Drop a hot particle onto the bed: the bed must come back and hold it up.
    let bed = s.all_particles();
    let k = (0..bed.len())
        .find(|&k| bed.id[k] == 3000 + 100)
        .expect("a bed particle");
    let p = bed.pos[k];
    s.add_particle([p[0], p[1], p[2] + 1.2], 1000.0, 2_000_000);
    for _ in 0..300 {
        s.step();
    }
    assert!(s.dormant_count() < 200, "bed particles returned");
    assert_eq!(s.len(), total + 1, "no particle lost between the stores");
    let all = s.all_particles();
    let q = (0..all.len())
        .find(|&k| all.id[k] == 2_000_000)
        .expect("the dropped particle");
    assert!(
        all.pos[q][2] > p[2] + 0.5,
        "it rests on the bed ({} vs bed {})",
        all.pos[q][2],
        p[2]
    );
}

#[test]
fn a_state_with_dormant_particles_resumes_bit_for_bit_on_any_thread_count() {
    let go = |threads: usize| {
        on_threads(threads, || {
            let mut a = block_with_dormant_bed();
            run(&mut a, 30);
            let snap = a.snapshot();
            assert!(snap.dormant.particles.len() >= 200);
            let mut b = block();
            b.dormant_batch = 64;
            b.restore(snap);
            run(&mut a, 50);
            run(&mut b, 50);
            assert_eq!(a.all_particles(), b.all_particles(), "resume diverged");
            a.all_particles().into_owned()
        })
    };
    assert_eq!(go(1), go(2));
}

#[test]
fn a_vent_under_dormant_crust_emits_on_top_of_it() {
    use lavascape::particles::{Emitter, Schedule, VentShape};
    let mut s = block_with_dormant_bed();
    assert_eq!(s.dormant_count(), 200);
    let bed = s.all_particles();
    let k = (0..bed.len())
        .find(|&k| bed.id[k] == 3000 + 50)
        .expect("a bed particle");
    let p = bed.pos[k];
    let mut e = Emitter::new(
        VentShape::Points(vec![[p[0], p[1]]]),
        Schedule::Bursts {
            per_burst: 1,
            interval: 1000.0,
        },
        1000.0,
        s.time + 1.0,
        5_000_000,
    );
    assert_eq!(e.emit(&mut s, 0.5), 1);
    let all = s.all_particles();
    let q = (0..all.len())
        .find(|&k| all.id[k] == 5_000_000)
        .expect("emitted");
    let nearest = (0..all.len())
        .filter(|&k| k != q)
        .map(|k| {
            (0..3)
                .map(|d| (all.pos[k][d] - all.pos[q][d]).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .fold(f64::INFINITY, f64::min);
    assert!(nearest >= 0.9, "placed {nearest} from a dormant particle");
}
