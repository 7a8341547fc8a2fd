//! What a saved eruption is made of: the fluid lava's speeds and temperatures, each fluid
//! particle's lava stiffness sum (eq. 3: sum over its neighbours within R of |f_d'|, what
//! the dt controller bounds), the largest eigenvalue of the fluid particles' stiffness
//! matrix (the dt limit symplectic Euler has on this state: docs/tradeoff.md, "The
//! controller's stiffness bound") and the solid lava in the step's arrays that no fluid
//! particle reaches. It tells which per-step savings a state leaves room for (docs/performance_history.md,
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
    let sum_max = q(1.0);
    let (lambda, iterations) = largest_stiffness_eigenvalue(&pos, &fluid, &temp, &grid, &mp);
    println!(
        "lava stiffness matrix of the fluid particles (solid partners fixed): largest eigenvalue {lambda:.2} ({iterations} power iterations), {:.3} of the largest stiffness sum {sum_max:.2}: symplectic Euler is stable up to dt = {:.3} (2 / omega), the controller takes {:.3} (sqrt 2 / sqrt(max sum))",
        lambda / sum_max,
        2.0 / (lambda / mp.m).sqrt(),
        std::f64::consts::SQRT_2 / (sum_max / mp.m).sqrt()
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

/// The largest eigenvalue of the fluid particles' lava stiffness matrix (each pair's block
/// `forces::pressure_jacobian`, the solid partners fixed) by power iteration, and the
/// iterations it took (it stops when the Rayleigh quotient, a lower bound of the
/// eigenvalue, moves by less than 1e-6 in 500). Gershgorin bounds it by twice the largest
/// stiffness sum; how far below that it lies is the controller's margin.
fn largest_stiffness_eigenvalue(
    pos: &[[f64; 3]],
    fluid: &[bool],
    temp: &[f64],
    grid: &CellGrid,
    mp: &ModelParams,
) -> (f64, usize) {
    let index: Vec<usize> = (0..pos.len()).filter(|&i| fluid[i]).collect();
    let mut slot = vec![usize::MAX; pos.len()];
    for (k, &i) in index.iter().enumerate() {
        slot[i] = k;
    }
    // Per fluid particle: its diagonal block and its (fluid partner, block) pairs.
    let mut diag = vec![[[0.0f64; 3]; 3]; index.len()];
    let mut off: Vec<Vec<(usize, [[f64; 3]; 3])>> = vec![Vec::new(); index.len()];
    let mut norm_sum_max = 0.0f64;
    for (k, &i) in index.iter().enumerate() {
        let mut norm_sum = 0.0;
        grid.for_each_near(&pos[i], |j| {
            let d = [
                pos[i][0] - pos[j][0],
                pos[i][1] - pos[j][1],
                pos[i][2] - pos[j][2],
            ];
            let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            if j == i || r >= mp.r_cut || r == 0.0 {
                return;
            }
            let k2 = forces::cohesion_k2(mp, forces::pair_temperature(temp[i], temp[j]));
            let a = forces::pressure_jacobian(mp, d, r, k2);
            norm_sum += a.iter().flatten().map(|v| v.abs()).sum::<f64>();
            for p in 0..3 {
                for q in 0..3 {
                    diag[k][p][q] += a[p][q];
                }
            }
            if fluid[j] {
                off[k].push((slot[j], a));
            }
        });
        norm_sum_max = norm_sum_max.max(norm_sum);
    }
    // Shifted so that every eigenvalue is positive and the iteration finds the top of the
    // spectrum (Gershgorin: |lambda| <= 2 x the largest row sum of block norms, each block's
    // norm at most the sum of its entries' magnitudes).
    let shift = 2.0 * norm_sum_max;
    let n = index.len();
    let mut x: Vec<[f64; 3]> = (0..n)
        .map(|k| {
            let s = (k as f64 * 0.618_033_988_75).fract();
            [s - 0.5, (s * 7.0).fract() - 0.5, (s * 13.0).fract() - 0.5]
        })
        .collect();
    let mut lambda = 0.0;
    let mut last = f64::INFINITY;
    let mut iterations = 0;
    for it in 0..20_000 {
        iterations = it + 1;
        let mut y = vec![[0.0f64; 3]; n];
        for k in 0..n {
            for p in 0..3 {
                let mut v = shift * x[k][p];
                for q in 0..3 {
                    v += diag[k][p][q] * x[k][q];
                }
                for (m, a) in &off[k] {
                    for q in 0..3 {
                        v -= a[p][q] * x[*m][q];
                    }
                }
                y[k][p] = v;
            }
        }
        let dot: f64 = (0..n)
            .map(|k| (0..3).map(|p| x[k][p] * y[k][p]).sum::<f64>())
            .sum();
        let xx: f64 = (0..n)
            .map(|k| (0..3).map(|p| x[k][p] * x[k][p]).sum::<f64>())
            .sum();
        lambda = dot / xx - shift;
        if it % 500 == 0 {
            if (lambda - last).abs() < 1e-6 * lambda.abs() {
                break;
            }
            last = lambda;
        }
        let norm = y.iter().flatten().map(|v| v * v).sum::<f64>().sqrt();
        for (xk, yk) in x.iter_mut().zip(&y) {
            for p in 0..3 {
                xk[p] = yk[p] / norm;
            }
        }
    }
    (lambda, iterations)
}
