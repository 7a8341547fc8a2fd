//! What a saved eruption is made of: the fluid lava's speeds and temperatures, each fluid
//! particle's lava stiffness sum (eq. 3: sum over its neighbours within R of |f_d'|, what
//! the dt controller bounds) and the solid lava in the step's arrays that no fluid particle
//! reaches. It tells which per-step savings a state leaves room for (docs/performance_history.md,
//! "Levers measured on the real eruption's states").
//!
//! `cargo run --release --example checkpoint_stats -- DIR/checkpoint.bin`
//!
//! Reads the checkpoint only. The model's parameters are the paper preset's (R = 1.5, the
//! lists' skin 0.3 c): a checkpoint of a scene with other parameters gives other sums.

use lavascape::campaign::checkpoint::Checkpoint;
use lavascape::particles::neighbours::CellGrid;
use lavascape::particles::{ModelParams, Phase, forces};

fn main() -> std::process::ExitCode {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: checkpoint_stats DIR/checkpoint.bin");
        return std::process::ExitCode::from(2);
    };
    let ck = match Checkpoint::load(std::path::Path::new(&path)) {
        Ok(ck) => ck,
        Err(e) => {
            eprintln!("{e}");
            return std::process::ExitCode::FAILURE;
        }
    };
    let Some(state) = ck.in_progress else {
        eprintln!("{path}: saved between eruptions; use one saved mid-eruption");
        return std::process::ExitCode::FAILURE;
    };
    let p = &state.sim.particles;
    let mp = ModelParams::paper();
    let reach = mp.r_cut + 0.3 * mp.c;
    let (grid, order) = CellGrid::build(&p.pos, reach);
    let pos: Vec<[f64; 3]> = order.iter().map(|&i| p.pos[i as usize]).collect();
    let at = |i: u32| i as usize;
    let fluid: Vec<bool> = order
        .iter()
        .map(|&i| p.phase[at(i)] == Phase::Fluid)
        .collect();
    let temp: Vec<f64> = order.iter().map(|&i| p.temp[at(i)]).collect();
    let dist = |a: &[f64; 3], b: &[f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };

    let mut speeds = Vec::new();
    let mut stiffness = Vec::new();
    let mut reached = vec![false; pos.len()];
    for i in (0..pos.len()).filter(|&i| fluid[i]) {
        let v = p.vel[at(order[i])];
        speeds.push(((v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt(), temp[i]));
        let mut k = 0.0;
        grid.for_each_near(&pos[i], |j| {
            let r = dist(&pos[i], &pos[j]);
            if j != i && r < reach {
                reached[j] = true;
            }
            if j != i && r < mp.r_cut {
                let k2 = forces::cohesion_k2(&mp, forces::pair_temperature(temp[i], temp[j]));
                k += forces::pressure_stiffness(&mp, r, k2);
            }
        });
        stiffness.push(k);
    }
    let solid = fluid.iter().filter(|f| !**f).count();
    let idle = (0..pos.len()).filter(|&j| !fluid[j] && !reached[j]).count();
    println!(
        "model time {}: {} particles in the step's arrays, {} fluid, {} solid ({} out of every fluid particle's reach of R + skin), {} dormant",
        state.sim.time,
        pos.len(),
        speeds.len(),
        solid,
        idle,
        state.sim.dormant.len()
    );
    if speeds.is_empty() {
        return std::process::ExitCode::SUCCESS;
    }
    let n = speeds.len() as f64;
    for limit in [1e-5, 1e-4, 1e-3, 1e-2] {
        let slow = speeds.iter().filter(|s| s.0 < limit).count();
        let hot = speeds
            .iter()
            .filter(|s| s.0 < limit && s.1 >= 850.0)
            .count();
        println!(
            "fluid slower than {limit:e} per unit time: {slow} ({:.1} %), {hot} of them at T >= 850",
            100.0 * slow as f64 / n
        );
    }
    stiffness.sort_by(f64::total_cmp);
    let q = |f: f64| stiffness[((stiffness.len() - 1) as f64 * f) as usize];
    println!(
        "lava stiffness sum per fluid particle: 10 % {:.2}, median {:.2}, 90 % {:.2}, 99 % {:.2}, max {:.2}",
        q(0.1),
        q(0.5),
        q(0.9),
        q(0.99),
        q(1.0)
    );
    for dt in [0.5f64, 0.75, 1.0] {
        // The diagonal bound of symplectic Euler for a particle: dt^2 k / m <= 2.
        let bound = 2.0 * mp.m / (dt * dt);
        let above = stiffness.iter().filter(|&&k| k > bound).count();
        println!(
            "dt {dt}: {above} fluid particles ({:.1} %) with a stiffness sum above 2 m / dt^2 = {bound:.2}",
            100.0 * above as f64 / n
        );
    }
    std::process::ExitCode::SUCCESS
}
