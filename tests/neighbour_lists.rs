//! The Verlet neighbour lists change when work is done, never what is computed: a state saved
//! between list rebuilds continues bit for bit, and the step is the same on 1 and 2 threads.

use lavascape::particles::Simulation;
use lavascape::particles::block::{BlockSpec, hot_block};

fn block() -> Simulation {
    hot_block(BlockSpec {
        fluid: 3000,
        solid: 200,
        dem_size: None,
    })
    .expect("block")
}

fn run(sim: &mut Simulation, steps: usize) {
    for _ in 0..steps {
        sim.step();
    }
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
    let mut b = block();
    b.restore(snap);
    run(&mut a, 60);
    run(&mut b, 60);
    assert_eq!(a.particles, b.particles, "the resumed run diverged");
    assert_eq!(a.counters, b.counters);
    // The lists were reused: far fewer rebuilds than steps.
    assert!(
        a.list_builds < 60,
        "{} rebuilds in 103 steps",
        a.list_builds
    );
}

#[test]
fn steps_are_identical_on_one_and_two_threads() {
    let go = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool")
            .install(|| {
                let mut s = block();
                run(&mut s, 80);
                s.particles
            })
    };
    assert_eq!(go(1), go(2));
}
