//! Running an ensemble's members: one after another on all of the pool's threads, or
//! several side by side, each in a pool of its own share of them.
//!
//! Reads: the members' scenes and the plan. Writes: `DIR/members/K/`, each member's run folder.
//! Returns: the members' reports, in member order.

use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

use super::{EnsemblePlan, EnsembleProgress};
use crate::campaign::run::{RunOptions, RunReport};
use crate::campaign::{CampaignOptions, Scene, run_campaign};
use crate::error::{Error, Result};

/// The progress of every member and the caller's callback, behind one lock.
struct Board<'a> {
    done: Vec<f64>,
    running: Vec<usize>,
    report: &'a mut (dyn FnMut(&EnsembleProgress) + Send),
}

impl Board<'_> {
    fn tell(&mut self) {
        let members = self.done.len();
        let p = EnsembleProgress {
            done: self.done.iter().sum::<f64>() / members.max(1) as f64,
            running: self.running.clone(),
        };
        (self.report)(&p);
    }
}

/// Runs every member (`scenes[k]`: member k's scene), `side_by_side` at a time on
/// `threads` threads, and returns their reports in member order. A member that fails sets the stop flag the others poll (the
/// plan's interrupt where it has one), so that they save their checkpoints and return;
/// the error of the lowest-numbered member that failed for another reason than the stop
/// is returned, else the first interruption.
pub(super) fn run_all(
    scenes: &[Scene],
    dir: &Path,
    plan: &EnsemblePlan,
    side_by_side: usize,
    threads: usize,
    progress: &mut (dyn FnMut(&EnsembleProgress) + Send),
) -> Result<Vec<RunReport>> {
    let n = scenes.len();
    let stop = plan
        .interrupt
        .clone()
        .unwrap_or_else(|| Arc::new(AtomicBool::new(false)));
    let board = Mutex::new(Board {
        done: vec![0.0; n],
        running: Vec::new(),
        report: progress,
    });
    let results: Vec<Mutex<Option<Result<RunReport>>>> = (0..n).map(|_| Mutex::new(None)).collect();
    let next = AtomicUsize::new(0);
    let worker = || {
        while !stop.load(Ordering::SeqCst) {
            let k = next.fetch_add(1, Ordering::SeqCst);
            if k >= n {
                break;
            }
            let r = run_member(&scenes[k], dir, plan, k, &stop, &board);
            if r.is_err() {
                stop.store(true, Ordering::SeqCst);
            }
            *results[k].lock().unwrap_or_else(PoisonError::into_inner) = Some(r);
        }
    };
    if side_by_side <= 1 {
        worker();
    } else {
        let per_member = threads_per_member(threads, side_by_side);
        std::thread::scope(|s| {
            for _ in 0..side_by_side {
                s.spawn(|| {
                    // A pool of its own, so that the member's step team is its share; where
                    // one cannot be made the member runs on the caller's pool (more threads
                    // than cores, the same bits).
                    match rayon::ThreadPoolBuilder::new()
                        .num_threads(per_member)
                        .build()
                    {
                        Ok(pool) => pool.install(worker),
                        Err(_) => worker(),
                    }
                });
            }
        });
    }
    let results: Vec<Option<Result<RunReport>>> = results
        .into_iter()
        .map(|m| m.into_inner().unwrap_or_else(PoisonError::into_inner))
        .collect();
    let mut reports = Vec::with_capacity(n);
    let mut interrupted = Vec::new();
    let mut failed = None;
    for r in results {
        match r {
            Some(Ok(report)) => reports.push(report),
            Some(Err(Error::Interrupted { checkpoint })) => interrupted.push(checkpoint),
            Some(Err(e)) => {
                failed.get_or_insert(e);
            }
            None => {}
        }
    }
    if let Some(e) = failed {
        return Err(e);
    }
    if reports.len() < n {
        // One member's checkpoint, or the folder of several (or of none, where the stop
        // came between members: those that ran are complete, the rest not started).
        return Err(Error::Interrupted {
            checkpoint: match <[_; 1]>::try_from(interrupted) {
                Ok([one]) => one,
                Err(_) => dir.join("members"),
            },
        });
    }
    Ok(reports)
}

/// The threads each member runs on when `side_by_side` of them share `threads`.
pub(super) fn threads_per_member(threads: usize, side_by_side: usize) -> usize {
    (threads / side_by_side.max(1)).max(1)
}

/// Member k, `member` (its scene), into `DIR/members/K/`.
fn run_member(
    member: &Scene,
    dir: &Path,
    plan: &EnsemblePlan,
    k: usize,
    stop: &Arc<AtomicBool>,
    board: &Mutex<Board>,
) -> Result<RunReport> {
    let lock = || board.lock().unwrap_or_else(PoisonError::into_inner);
    let member_dir = dir.join("members").join(k.to_string());
    let opts = CampaignOptions {
        run: RunOptions {
            max_model_time: plan.max_model_time,
            // The caller has logged the terrain's warnings once.
            quiet_terrain: true,
        },
        resume: CampaignOptions::resume_in(plan.resume, &member_dir),
        interrupt: Some(Arc::clone(stop)),
    };
    {
        let mut b = lock();
        b.running.push(k);
        b.running.sort_unstable();
        b.tell();
    }
    let eruptions = member.eruption.len().max(1) as f64;
    let report = run_campaign(member, &member_dir, &opts, &mut |e, f| {
        let mut b = lock();
        b.done[k] = (e as f64 + f.clamp(0.0, 1.0)) / eruptions;
        b.tell();
    });
    let mut b = lock();
    b.running.retain(|&r| r != k);
    if report.is_ok() {
        b.done[k] = 1.0;
    }
    b.tell();
    report
}
