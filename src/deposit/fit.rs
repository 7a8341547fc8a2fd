//! The least-squares fit of a deposit's thickness (faer sparse Cholesky).
//!
//! Unknowns: the thickness t_k at the nodes of the footprint grown by `margin` nodes
//! (every other node of the DEM is held at exactly 0). Minimised:
//!
//! `sum_k (t_k - d_k)^2 + smoothness * sum (second differences of t along rows and columns)^2`
//!
//! where d_k is the cloud-in-cell target thickness; the second differences are centred at
//! every node of the window with both neighbours in it, so the fixed zeros around the
//! footprint enter as boundary values. The data term reaches every unknown, so the normal
//! matrix is symmetric positive definite. Constraints:
//! - volume: `sum_k t_k A = V` exactly, by a Lagrange multiplier: with M the normal matrix,
//!   solve `M x = d` and `M y = 1` with one factorisation and take `t = x + mu y`,
//!   `mu = (V / A - sum x) / sum y`;
//! - no negative thickness: nodes that come out negative are fixed at 0 and the problem is
//!   solved again (an active set), until none is negative.
//!
//! The symbolic factorisation is kept and reused when the next fit has the same pattern.

use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Llt, SymbolicLlt};
use faer::sparse::{SparseColMat, Triplet};
use faer::{Mat, Side};

use crate::deposit::Thickness;
use crate::error::{Error, Result};
use crate::terrain::{Heightfield, Window};

/// Options of the fit.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FitOptions {
    /// Weight of the second-difference term against the data term.
    pub smoothness: f64,
    /// Nodes around the footprint that may take thickness.
    pub margin: usize,
    /// Active-set rounds before giving up on exact non-negativity (then negatives are
    /// clipped and the positive part rescaled to the volume).
    pub max_rounds: usize,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            smoothness: 1.0,
            margin: 2,
            max_rounds: 40,
        }
    }
}

/// A reusable fitter (keeps the last symbolic factorisation).
#[derive(Default)]
pub struct FitSolver {
    pub options: FitOptions,
    cache: Option<(Window, Vec<u32>, SymbolicLlt<usize>)>,
    /// How many fits reused a symbolic factorisation (for tests and reports).
    pub symbolic_reuses: usize,
}

impl FitSolver {
    pub fn new(options: FitOptions) -> Self {
        FitSolver {
            options,
            ..Default::default()
        }
    }

    /// Fits the thickness over `window` of `dem` to `target` (row-major over the window)
    /// holding `volume_m3`.
    pub fn fit(
        &mut self,
        dem: &Heightfield,
        window: Window,
        target: &[f64],
        volume_m3: f64,
    ) -> Result<Thickness> {
        let (wc, wr) = (window.cols, window.rows);
        if target.len() != wc * wr {
            return Err(Error::invalid("fit: target does not match the window"));
        }
        let area = dem.transform.cell_width * dem.transform.cell_height;
        // Unknowns: footprint grown by the margin, valid nodes only.
        let m = self.options.margin as isize;
        let mut unknown = vec![false; wc * wr];
        for r in 0..wr {
            for c in 0..wc {
                if target[r * wc + c] <= 0.0 {
                    continue;
                }
                for dr in -m..=m {
                    for dc in -m..=m {
                        let (rr, cc) = (r as isize + dr, c as isize + dc);
                        if rr >= 0 && cc >= 0 && (rr as usize) < wr && (cc as usize) < wc {
                            unknown[rr as usize * wc + cc as usize] = true;
                        }
                    }
                }
            }
        }
        for r in 0..wr {
            for c in 0..wc {
                if !dem.is_valid(window.col0 + c, window.row0 + r) {
                    unknown[r * wc + c] = false;
                }
            }
        }
        let mut t = vec![0.0; wc * wr];
        for _round in 0..self.options.max_rounds {
            let list: Vec<u32> = (0..wc * wr)
                .filter(|&k| unknown[k])
                .map(|k| k as u32)
                .collect();
            if list.is_empty() {
                break;
            }
            let sol = self.solve(window, &list, target, volume_m3 / area)?;
            t.iter_mut().for_each(|v| *v = 0.0);
            let mut negative = false;
            for (&k, &v) in list.iter().zip(&sol) {
                t[k as usize] = v;
                if v < -1e-12 {
                    unknown[k as usize] = false;
                    negative = true;
                }
            }
            if !negative {
                break;
            }
        }
        // Exact non-negativity whatever happened above, volume restored on the rest.
        let mut pos_sum = 0.0;
        for v in &mut t {
            if *v < 0.0 {
                *v = 0.0;
            }
            pos_sum += *v;
        }
        if pos_sum > 0.0 {
            let s = volume_m3 / area / pos_sum;
            t.iter_mut().for_each(|v| *v *= s);
        }
        let volume = t.iter().sum::<f64>() * area;
        Ok(Thickness {
            window,
            values: t,
            volume_m3: volume,
            target_volume_m3: volume_m3,
        })
    }

    /// Solves the equality-constrained problem on the unknowns `list` (window indices).
    fn solve(
        &mut self,
        window: Window,
        list: &[u32],
        target: &[f64],
        sum_t: f64,
    ) -> Result<Vec<f64>> {
        let (wc, wr) = (window.cols, window.rows);
        let n = list.len();
        let mut index = vec![u32::MAX; wc * wr];
        for (i, &k) in list.iter().enumerate() {
            index[k as usize] = i as u32;
        }
        let lambda = self.options.smoothness;
        // Lower triangle of M, row by row: each unknown couples with at most 12 others.
        let mut rows: Vec<Vec<(u32, f64)>> = vec![Vec::new(); n];
        let mut add = |a: u32, b: u32, v: f64| {
            let (hi, lo) = if a >= b { (a, b) } else { (b, a) };
            let row = &mut rows[hi as usize];
            match row.iter_mut().find(|e| e.0 == lo) {
                Some(e) => e.1 += v,
                None => row.push((lo, v)),
            }
        };
        for i in 0..n as u32 {
            add(i, i, 1.0);
        }
        if lambda > 0.0 {
            for r in 0..wr {
                for c in 0..wc {
                    let mut stencils: [Option<[usize; 3]>; 2] = [None, None];
                    if c > 0 && c + 1 < wc {
                        let k = r * wc + c;
                        stencils[0] = Some([k - 1, k, k + 1]);
                    }
                    if r > 0 && r + 1 < wr {
                        let k = r * wc + c;
                        stencils[1] = Some([k - wc, k, k + wc]);
                    }
                    for st in stencils.into_iter().flatten() {
                        let coef = [1.0, -2.0, 1.0];
                        for a in 0..3 {
                            let ia = index[st[a]];
                            if ia == u32::MAX {
                                continue;
                            }
                            for b in 0..=a {
                                let ib = index[st[b]];
                                if ib == u32::MAX {
                                    continue;
                                }
                                let v = lambda * coef[a] * coef[b];
                                // Each unordered pair once: the lower triangle of s s^T.
                                add(ia, ib, v);
                            }
                        }
                    }
                }
            }
        }
        let mut triplets = Vec::with_capacity(rows.iter().map(Vec::len).sum());
        for (i, row) in rows.iter().enumerate() {
            for &(j, v) in row {
                triplets.push(Triplet::new(i, j as usize, v));
            }
        }
        let mat =
            SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &triplets).map_err(|e| {
                Error::invalid(format!("fit: could not build the normal matrix: {e:?}"))
            })?;
        let symbolic = match &self.cache {
            Some((w, l, s)) if *w == window && l.as_slice() == list => {
                self.symbolic_reuses += 1;
                s.clone()
            }
            _ => {
                let s = SymbolicLlt::try_new(mat.symbolic(), Side::Lower).map_err(|e| {
                    Error::invalid(format!("fit: symbolic factorisation failed: {e:?}"))
                })?;
                self.cache = Some((window, list.to_vec(), s.clone()));
                s
            }
        };
        let llt = Llt::try_new_with_symbolic(symbolic, mat.as_ref(), Side::Lower).map_err(|e| {
            Error::invalid(format!(
                "fit: Cholesky failed (matrix not positive definite): {e:?}"
            ))
        })?;
        let mut rhs = Mat::<f64>::zeros(n, 2);
        for (i, &k) in list.iter().enumerate() {
            rhs[(i, 0)] = target[k as usize];
            rhs[(i, 1)] = 1.0;
        }
        llt.solve_in_place(rhs.as_mut());
        let (sx, sy): (f64, f64) =
            (0..n).fold((0.0, 0.0), |(a, b), i| (a + rhs[(i, 0)], b + rhs[(i, 1)]));
        let mu = if sy != 0.0 { (sum_t - sx) / sy } else { 0.0 };
        Ok((0..n).map(|i| rhs[(i, 0)] + mu * rhs[(i, 1)]).collect())
    }
}
