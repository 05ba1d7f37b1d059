//! The local executor: the missing evaluations of a generation on the current rayon pool,
//! while a writer thread hands each result to the sink as it arrives and watches for a stop.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;

use rayon::prelude::*;

use super::{Executor, Job, Sink, StreamSink, Work};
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

    /// The current rayon pool's threads.
    fn slots(&self) -> usize {
        rayon::current_num_threads().max(1)
    }

    /// `slots` worker threads take children from a queue; this thread hands them out,
    /// delivers each result as it arrives and watches for a stop (then the running children
    /// finish and are delivered).
    fn evaluate_stream(
        &mut self,
        study: i64,
        _population: usize,
        sink: &mut dyn StreamSink,
    ) -> Result<(), StudyError> {
        let slots = self.slots();
        let evaluator = self.evaluator;
        let (job_tx, job_rx) = mpsc::channel::<Job>();
        let job_rx = std::sync::Mutex::new(job_rx);
        let (done_tx, done_rx) = mpsc::channel::<(u64, Result<(Evaluated, f64), String>)>();
        std::thread::scope(|s| {
            for _ in 0..slots {
                let done_tx = done_tx.clone();
                let job_rx = &job_rx;
                s.spawn(move || {
                    loop {
                        let next = match job_rx.lock() {
                            Ok(rx) => rx.recv(),
                            Err(_) => return,
                        };
                        let Ok(job) = next else { return };
                        let started = std::time::Instant::now();
                        let outcome =
                            catch_unwind(AssertUnwindSafe(|| evaluator.evaluate(&job.candidate)))
                                .map(|o| (o, started.elapsed().as_secs_f64()))
                                .map_err(|panic| {
                                    panic
                                        .downcast_ref::<String>()
                                        .cloned()
                                        .or_else(|| {
                                            panic.downcast_ref::<&str>().map(|s| s.to_string())
                                        })
                                        .unwrap_or_else(|| "unknown panic".into())
                                });
                        if done_tx.send((job.key, outcome)).is_err() {
                            return;
                        }
                    }
                });
            }
            drop(done_tx);
            let result = (|| -> Result<(), StudyError> {
                let mut running = 0usize;
                let mut stopping = false;
                loop {
                    if !stopping && sink.stop_requested()? {
                        stopping = true;
                    }
                    if !stopping && running < slots {
                        for job in sink.next_jobs(slots - running)? {
                            running += 1;
                            // The workers outlive this loop, so the queue is open.
                            let _ = job_tx.send(job);
                        }
                    }
                    if running == 0 {
                        return Ok(());
                    }
                    match done_rx.recv_timeout(STOP_POLL) {
                        Ok((key, Ok((outcome, wall_s)))) => {
                            running -= 1;
                            sink.deliver(key, outcome, wall_s)?;
                        }
                        Ok((_, Err(message))) => {
                            return Err(StudyError::Panicked { study, message });
                        }
                        Err(mpsc::RecvTimeoutError::Timeout) => {}
                        Err(mpsc::RecvTimeoutError::Disconnected) => {
                            return Err(StudyError::Panicked {
                                study,
                                message: "every evaluation worker is gone".into(),
                            });
                        }
                    }
                }
            })();
            // Closing the queue ends the workers once their current child is done.
            drop(job_tx);
            result
        })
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
