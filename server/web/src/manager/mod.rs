//! Runs studies on worker threads (never on the async runtime), a bounded number at once, the
//! rest waiting in a FIFO queue. The manager holds the database's runner lock for its whole
//! life, so no `jetcodesign study run` can work on the same database meanwhile. On start it
//! re-queues the studies a previous server left running or queued; since the runner replays a
//! study from its rows, a resumed study ends with exactly the results of an uninterrupted run.
//! A study is only queued once its robot rebuilds with the recorded content; one whose files
//! changed is refused (resume) or held (start-up) with its row untouched.
//!
//! Runner events are fanned out to per-study broadcast channels (the WebSocket streams).
//!
//! A closed evaluation gate ([`Manager::close_gate`]) makes every worker wait at its run's
//! evaluation boundaries, so that a caller can look at queued and running studies that cannot
//! finish meanwhile (the tests do: how fast a study flies must not decide what they see).

use std::collections::{HashMap, VecDeque};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::Instant;

use jc_store::{RunnerLock, Store, StoreError, StoreOptions, StudyState};
use jc_study::runner::study_config;
use jc_study::{Event, RunOutcome, StudyError, run_stored_study, study_robot};
use tokio::sync::{broadcast, watch};

mod error;
mod progress;

pub use error::ManagerError;
pub use progress::{StateEvent, StudyEvent};
use progress::{observe, state_event};

/// Studies running at once unless `serve --max-running` says otherwise.
pub const DEFAULT_MAX_RUNNING: usize = 1;

/// Events buffered per study for a slow subscriber before it lags (and is resynchronised).
pub const CHANNEL_CAPACITY: usize = 1024;

/// What the manager knows about one study beyond its row.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Managed {
    /// 0 = next to start; `None` when not queued.
    pub queue_position: Option<usize>,
    /// A worker runs it now.
    pub running: bool,
    /// A stop was asked for while it runs.
    pub stop_requested: bool,
    /// Estimated seconds to finish, from this run's pace.
    pub eta_s: Option<f64>,
    /// Why the server did not resume this study on start-up (its robot's files changed or
    /// vanished); its stored row is as the previous server left it.
    pub held: Option<String>,
}

/// The study manager (one per server, shared by every request).
pub struct Manager {
    db_path: PathBuf,
    max_running: usize,
    lock: RunnerLock,
    inner: Mutex<Inner>,
    /// Signalled whenever a worker ends.
    ended: Condvar,
    /// Signalled whenever a worker waiting at the gate may go on.
    gate_moved: Condvar,
    /// Turns true when the server shuts down (WebSocket streams close on it).
    closing: watch::Sender<bool>,
}

#[derive(Default)]
pub(super) struct Inner {
    queue: VecDeque<i64>,
    running: HashMap<i64, Worker>,
    channels: HashMap<i64, broadcast::Sender<StudyEvent>>,
    /// Studies left running or queued whose robot no longer rebuilds, with the reason.
    held: HashMap<i64, String>,
    shutting_down: bool,
    /// `None`: the gate is open; `Some(n)`: closed, letting `n` more evaluations be stored.
    gate: Option<usize>,
}

struct Worker {
    /// Set on server shutdown: the study stops at an evaluation boundary and is re-queued.
    interrupt: Arc<AtomicBool>,
    /// The user asked for the stop (it stays stopped, even across a shutdown).
    user_stop: bool,
    pace: Arc<Mutex<Pace>>,
    thread: Option<JoinHandle<()>>,
}

/// Progress of the current run, for the ETA.
#[derive(Debug, Clone, Copy)]
pub(super) struct Pace {
    pub(super) started: Instant,
    pub(super) session_done: usize,
    pub(super) done: usize,
    pub(super) total: usize,
}

impl Pace {
    fn eta_s(&self) -> Option<f64> {
        (self.session_done > 0).then(|| {
            let per_eval = self.started.elapsed().as_secs_f64() / self.session_done as f64;
            per_eval * self.total.saturating_sub(self.done) as f64
        })
    }
}

pub(super) fn lock(m: &Mutex<Inner>) -> MutexGuard<'_, Inner> {
    // A panicking worker is caught before it touches the state, so poisoning carries no
    // half-made change: keep going with the data.
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl Manager {
    /// Opens (creating or migrating) the database, takes its runner lock, and re-queues the
    /// studies a previous server left `running` (interrupted) or `queued`, then starts them.
    /// One whose robot no longer rebuilds with the recorded content is held instead: its row
    /// stays as it was (not failed), the reason goes to the log and to [`Managed::held`], and
    /// a resume once the files are back queues it.
    pub fn start(db_path: &Path, max_running: usize) -> Result<Arc<Self>, ManagerError> {
        if max_running == 0 {
            return Err(ManagerError::MaxRunning(max_running));
        }
        let store = Store::open(db_path)?;
        let runner_lock = RunnerLock::acquire(db_path)?;
        let studies = store.studies()?;
        let mut queue = VecDeque::new();
        let mut held = HashMap::new();
        // Interrupted studies first: they were started before anything still queued.
        let active = studies
            .iter()
            .filter(|s| s.state == StudyState::Running)
            .chain(studies.iter().filter(|s| s.state == StudyState::Queued));
        for s in active {
            if let Err(e) = study_robot(s) {
                let reason = format!("not resumed: {e}");
                eprintln!("study {}: {reason}", s.id);
                held.insert(s.id, reason);
                continue;
            }
            if s.state == StudyState::Running {
                store.set_state(s.id, StudyState::Queued, None)?;
            }
            queue.push_back(s.id);
        }
        let manager = Arc::new(Self {
            db_path: db_path.to_path_buf(),
            max_running,
            lock: runner_lock,
            inner: Mutex::new(Inner {
                queue,
                held,
                ..Inner::default()
            }),
            ended: Condvar::new(),
            gate_moved: Condvar::new(),
            closing: watch::channel(false).0,
        });
        manager.dispatch(&mut lock(&manager.inner));
        Ok(manager)
    }

    /// The database the manager runs studies on.
    pub fn db_path(&self) -> &Path {
        &self.db_path
    }

    /// Studies allowed to run at once.
    pub fn max_running(&self) -> usize {
        self.max_running
    }

    fn open(&self) -> Result<Store, StoreError> {
        Store::open_writable(&self.db_path, false, StoreOptions::default())
    }

    /// The event stream of a study (created on first use).
    pub fn subscribe(&self, id: i64) -> broadcast::Receiver<StudyEvent> {
        let mut inner = lock(&self.inner);
        Self::sender(&mut inner, id).subscribe()
    }

    /// Studies running and queued now.
    pub fn active(&self) -> (Vec<i64>, Vec<i64>) {
        let inner = lock(&self.inner);
        let mut running: Vec<i64> = inner.running.keys().copied().collect();
        running.sort_unstable();
        (running, inner.queue.iter().copied().collect())
    }

    /// Ends every event stream (the first step of a shutdown, so that open WebSockets do
    /// not hold the server up).
    pub fn close_streams(&self) {
        self.closing.send_replace(true);
    }

    /// Turns true when the server shuts down.
    pub fn closing(&self) -> watch::Receiver<bool> {
        self.closing.subscribe()
    }

    fn sender(inner: &mut Inner, id: i64) -> broadcast::Sender<StudyEvent> {
        inner
            .channels
            .entry(id)
            .or_insert_with(|| broadcast::channel(CHANNEL_CAPACITY).0)
            .clone()
    }

    /// What the manager knows about a study.
    pub fn managed(&self, id: i64) -> Managed {
        let inner = lock(&self.inner);
        Self::managed_locked(&inner, id)
    }

    pub(super) fn managed_locked(inner: &Inner, id: i64) -> Managed {
        let queue_position = inner.queue.iter().position(|&q| q == id);
        match inner.running.get(&id) {
            Some(w) => Managed {
                queue_position,
                running: true,
                stop_requested: w.user_stop,
                eta_s: w.pace.lock().ok().and_then(|p| p.eta_s()),
                held: None,
            },
            None => Managed {
                queue_position,
                held: inner.held.get(&id).cloned(),
                ..Managed::default()
            },
        }
    }

    /// The state event of a study as stored now.
    pub fn state_event(&self, store: &Store, id: i64) -> Result<StateEvent, StoreError> {
        let managed = self.managed(id);
        state_event(store, id, &managed)
    }

    fn publish(inner: &mut Inner, id: i64, event: StudyEvent) {
        // No subscriber is not an error: nobody is watching this study.
        let _ = Self::sender(inner, id).send(event);
    }

    fn publish_state(&self, inner: &mut Inner, store: &Store, id: i64) {
        let managed = Self::managed_locked(inner, id);
        if let Ok(event) = state_event(store, id, &managed) {
            Self::publish(inner, id, StudyEvent::State(event));
        }
    }

    /// Queues a newly created study.
    pub fn enqueue(self: &Arc<Self>, id: i64) -> Result<(), ManagerError> {
        let mut inner = lock(&self.inner);
        if inner.shutting_down {
            return Err(ManagerError::ShuttingDown);
        }
        if !inner.queue.contains(&id) && !inner.running.contains_key(&id) {
            inner.queue.push_back(id);
        }
        let store = self.open()?;
        self.publish_state(&mut inner, &store, id);
        self.dispatch(&mut inner);
        Ok(())
    }

    /// Stops a study: a queued one at once, a running one after its running evaluations
    /// (the runner polls the stop flag). Returns the state right after the request.
    pub fn stop(&self, id: i64) -> Result<StateEvent, ManagerError> {
        let mut inner = lock(&self.inner);
        let store = self.open()?;
        let study = store.study(id)?;
        if let Some(pos) = inner.queue.iter().position(|&q| q == id) {
            inner.queue.remove(pos);
            store.set_state(id, StudyState::Stopped, None)?;
        } else if inner.held.remove(&id).is_some() {
            store.set_state(id, StudyState::Stopped, None)?;
        } else if let Some(worker) = inner.running.get_mut(&id) {
            store.request_stop(id)?;
            // Also through the worker's own flag: a run that has not reached its start yet
            // clears the stored request when it marks itself running.
            worker.interrupt.store(true, Ordering::SeqCst);
            worker.user_stop = true;
            // A stopped study goes past the gate (to stop at its next boundary).
            self.gate_moved.notify_all();
        } else {
            return Err(ManagerError::NotActive {
                id,
                state: study.state,
            });
        }
        self.publish_state(&mut inner, &store, id);
        let managed = Self::managed_locked(&inner, id);
        Ok(state_event(&store, id, &managed)?)
    }

    /// Queues a stopped, failed or held study again; it continues where it left off. A study
    /// whose robot files changed or vanished is refused with the file's name, and nothing
    /// about it changes.
    pub fn resume(self: &Arc<Self>, id: i64) -> Result<StateEvent, ManagerError> {
        // Rebuilding the robot hashes every mesh: do it before taking the manager's lock.
        let study = self.open()?.study(id)?;
        let robot_check = match study.state {
            StudyState::Finished => Ok(()),
            _ => study_robot(&study).map(drop),
        };
        let mut inner = lock(&self.inner);
        if inner.shutting_down {
            return Err(ManagerError::ShuttingDown);
        }
        let store = self.open()?;
        let study = store.study(id)?;
        if inner.running.contains_key(&id) {
            return Err(ManagerError::AlreadyRunning(id));
        }
        if inner.queue.contains(&id) {
            return Err(ManagerError::AlreadyQueued(id));
        }
        if study.state == StudyState::Finished {
            return Err(ManagerError::AlreadyFinished(id));
        }
        robot_check.map_err(ManagerError::Robot)?;
        inner.held.remove(&id);
        store.set_state(id, StudyState::Queued, None)?;
        inner.queue.push_back(id);
        self.publish_state(&mut inner, &store, id);
        self.dispatch(&mut inner);
        let managed = Self::managed_locked(&inner, id);
        Ok(state_event(&store, id, &managed)?)
    }

    /// Deletes a study and everything stored about it; a running one is stopped first (this
    /// waits for its running evaluations, so call it off the async runtime).
    pub fn delete(&self, id: i64) -> Result<(), ManagerError> {
        let mut inner = lock(&self.inner);
        let store = self.open()?;
        store.study(id)?;
        inner.held.remove(&id);
        loop {
            inner.queue.retain(|&q| q != id);
            let Some(worker) = inner.running.get_mut(&id) else {
                break;
            };
            if !worker.user_stop {
                store.request_stop(id)?;
                worker.user_stop = true;
                self.gate_moved.notify_all();
            }
            inner = self.ended.wait(inner).unwrap_or_else(|e| e.into_inner());
        }
        store.delete_study(id)?;
        // Dropping the sender ends the study's event streams.
        inner.channels.remove(&id);
        Ok(())
    }

    /// Server shutdown: running studies stop at their next evaluation boundary and are left
    /// `queued`, so the next start resumes them; waits for their workers to end.
    pub fn shutdown(&self) {
        let threads: Vec<JoinHandle<()>> = {
            let mut inner = lock(&self.inner);
            inner.shutting_down = true;
            inner
                .running
                .values_mut()
                .filter_map(|w| {
                    w.interrupt.store(true, Ordering::SeqCst);
                    w.thread.take()
                })
                .collect()
        };
        self.gate_moved.notify_all();
        self.closing.send_replace(true);
        for t in threads {
            // A worker catches its own panics; a join error leaves nothing more to do.
            let _ = t.join();
        }
    }

    /// Closes the evaluation gate: from now on every worker waits at its run's next evaluation
    /// boundary (the start of the run, and each evaluation it stores) until the gate lets more
    /// through ([`Manager::let_through`]) or opens ([`Manager::open_gate`]), its study is
    /// stopped, or the server shuts down. A study behind the closed gate cannot finish.
    pub fn close_gate(&self) {
        lock(&self.inner).gate.get_or_insert(0);
    }

    /// Lets `n` more evaluations through the closed gate (counted over every worker), after
    /// which the workers wait again; does nothing while the gate is open.
    pub fn let_through(&self, n: usize) {
        if let Some(left) = lock(&self.inner).gate.as_mut() {
            *left += n;
        }
        self.gate_moved.notify_all();
    }

    /// Opens the evaluation gate: every worker goes on, and no worker waits from now on.
    pub fn open_gate(&self) {
        lock(&self.inner).gate = None;
        self.gate_moved.notify_all();
    }

    /// A worker at an evaluation boundary of study `id` (`stored`: it has just stored an
    /// evaluation): waits while the gate is closed with nothing left to let through.
    fn pass_gate(&self, id: i64, stored: bool) {
        let mut inner = lock(&self.inner);
        if stored && let Some(left) = inner.gate.as_mut() {
            *left = left.saturating_sub(1);
        }
        while inner.gate == Some(0)
            && !inner.shutting_down
            && inner.running.get(&id).is_some_and(|w| !w.user_stop)
        {
            inner = self
                .gate_moved
                .wait(inner)
                .unwrap_or_else(|e| e.into_inner());
        }
    }

    /// Starts queued studies while there are free slots.
    fn dispatch(self: &Arc<Self>, inner: &mut Inner) {
        while !inner.shutting_down && inner.running.len() < self.max_running {
            let Some(id) = inner.queue.pop_front() else {
                break;
            };
            let interrupt = Arc::new(AtomicBool::new(false));
            let pace = Arc::new(Mutex::new(Pace {
                started: Instant::now(),
                session_done: 0,
                done: 0,
                total: 0,
            }));
            let sender = Self::sender(inner, id);
            let me = Arc::clone(self);
            let (flag, p) = (Arc::clone(&interrupt), Arc::clone(&pace));
            let spawned = std::thread::Builder::new()
                .name(format!("study-{id}"))
                .spawn(move || me.work(id, flag, p, sender));
            match spawned {
                Ok(thread) => {
                    inner.running.insert(
                        id,
                        Worker {
                            interrupt,
                            user_stop: false,
                            pace,
                            thread: Some(thread),
                        },
                    );
                }
                Err(e) => {
                    if let Ok(store) = self.open() {
                        let msg = format!("cannot start a worker thread: {e}");
                        let _ = store.set_state(id, StudyState::Failed, Some(&msg));
                        self.publish_state(inner, &store, id);
                    }
                }
            }
        }
    }

    /// A worker thread: runs one study to its end, records how it ended, starts the next.
    fn work(
        self: Arc<Self>,
        id: i64,
        interrupt: Arc<AtomicBool>,
        pace: Arc<Mutex<Pace>>,
        sender: broadcast::Sender<StudyEvent>,
    ) {
        let result = catch_unwind(AssertUnwindSafe(|| {
            self.run_one(id, &interrupt, &pace, &sender)
        }))
        .unwrap_or_else(|panic| {
            let message = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "unknown panic".into());
            Err(format!("the study worker panicked: {message}"))
        });
        let mut inner = lock(&self.inner);
        let worker = inner.running.remove(&id);
        let user_stop = worker.as_ref().is_some_and(|w| w.user_stop);
        if let Ok(store) = self.open() {
            // Recording the end may fail (e.g. the database vanished); the study then keeps
            // its last stored state and is picked up on the next start.
            match &result {
                Ok(RunOutcome::Stopped) if inner.shutting_down && !user_stop => {
                    let _ = store.set_state(id, StudyState::Queued, None);
                }
                Ok(_) => {}
                Err(message) => {
                    if store.study(id).is_ok() {
                        let _ = store.set_state(id, StudyState::Failed, Some(message));
                    }
                }
            }
            self.publish_state(&mut inner, &store, id);
        }
        self.dispatch(&mut inner);
        drop(inner);
        self.ended.notify_all();
    }

    fn run_one(
        &self,
        id: i64,
        interrupt: &AtomicBool,
        pace: &Mutex<Pace>,
        sender: &broadcast::Sender<StudyEvent>,
    ) -> Result<RunOutcome, String> {
        let text = |e: StudyError| e.to_string();
        let mut store = self.open().map_err(|e| e.to_string())?;
        let study = store.study(id).map_err(|e| e.to_string())?;
        // Stopped from elsewhere (`jetcodesign study stop`) while it waited in the queue.
        if !matches!(study.state, StudyState::Queued | StudyState::Running) {
            return Ok(RunOutcome::Stopped);
        }
        // Fails early (before the observer is set up) on an unreadable configuration.
        study_config(&study).map_err(text)?;
        // The observer reads the stored rows on a connection of its own (the runner's is busy).
        let reader = Store::open_read_only(&self.db_path).map_err(|e| e.to_string())?;
        let mut front: Vec<[f64; 2]> = Vec::new();
        let inner = &self.inner;
        let mut observer = move |event: &Event| {
            observe(event, id, &reader, &mut front, pace, sender, inner);
            match event {
                Event::Started { .. } => self.pass_gate(id, false),
                Event::Evaluated { .. } => self.pass_gate(id, true),
                _ => {}
            }
        };
        // On the executor stored with the study (local pool or Slurm); its notes go to the log.
        let log = Box::new(move |note: &str| eprintln!("study {id}: {note}"));
        run_stored_study(&mut store, &self.lock, id, interrupt, &mut observer, log).map_err(text)
    }
}
