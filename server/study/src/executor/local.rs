//! The local executor: the missing evaluations of a generation on the current rayon pool,
//! while a writer thread hands each result to the sink as it arrives and watches for a stop.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;

use rayon::prelude::*;

use super::{Executor, Sink, Work};
use crate::error::StudyError;
use crate::evaluator::{Evaluated, Evaluator};
use crate::runner::STOP_POLL;

/// Evaluates on this machine's thread pool with `evaluator`.
pub struct LocalExecutor<'a, E> {
    evaluator: &'a E,
}

impl<'a, E: Evaluator> LocalExecutor<'a, E> {
    /// An executor calling `evaluator` on the current rayon pool.
    pub fn new(evaluator: &'a E) -> Self {
        Self { evaluator }
    }
}

impl<E: Evaluator> Executor for LocalExecutor<'_, E> {
    fn prunes(&self) -> bool {
        true
    }

    fn evaluate(&mut self, work: &Work<'_>, sink: &mut dyn Sink) -> Result<(), StudyError> {
        let halt = AtomicBool::new(false);
        let (tx, rx) = mpsc::channel::<(usize, Evaluated, f64)>();
        let evaluator = self.evaluator;
        let halt_ref = &halt;
        let (evaluated, written) = std::thread::scope(|s| {
            let writer = s.spawn(move || -> Result<(), StudyError> {
                let result = loop {
                    match rx.recv_timeout(STOP_POLL) {
                        Ok((index, outcome, wall_s)) => {
                            if let Err(e) = sink.deliver(index, outcome, wall_s) {
                                break Err(e);
                            }
                        }
                        Err(mpsc::RecvTimeoutError::Timeout) => {}
                        Err(mpsc::RecvTimeoutError::Disconnected) => break Ok(()),
                    }
                    if !halt_ref.load(Ordering::SeqCst) {
                        match sink.stop_requested() {
                            Ok(true) => halt_ref.store(true, Ordering::SeqCst),
                            Ok(false) => {}
                            Err(e) => break Err(e),
                        }
                    }
                };
                // On an error, stop starting evaluations; the running ones are dropped.
                if result.is_err() {
                    halt_ref.store(true, Ordering::SeqCst);
                }
                result
            });
            let evaluated = catch_unwind(AssertUnwindSafe(|| {
                work.missing.par_iter().for_each_with(tx, |tx, &index| {
                    if halt_ref.load(Ordering::SeqCst) {
                        return;
                    }
                    let started = std::time::Instant::now();
                    let candidate = &work.candidates[index];
                    let outcome = match work.prune {
                        Some(rule) => evaluator.evaluate_pruned(candidate, rule),
                        None => evaluator.evaluate(candidate),
                    };
                    // A closed channel means the writer failed; its error is reported.
                    let _ = tx.send((index, outcome, started.elapsed().as_secs_f64()));
                })
            }));
            (evaluated, writer.join())
        });
        if let Err(panic) = evaluated {
            let message = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "unknown panic".into());
            return Err(StudyError::Panicked {
                study: work.study,
                message,
            });
        }
        match written {
            Ok(result) => result,
            Err(_) => Err(StudyError::Panicked {
                study: work.study,
                message: "the result writer panicked".into(),
            }),
        }
    }
}
