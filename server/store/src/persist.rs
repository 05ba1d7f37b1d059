//! `jc-study`'s persistence interface over this crate's SQLite [`Store`], and the runner lock
//! as its [`RunnerLease`]. Each method is the inherent one of the same name; the errors keep
//! their [`StoreError`] inside the [`PersistError`] (the web layer maps them to HTTP statuses).

use std::path::Path;

use jc_study::StudyError;
use jc_study::persist::{
    EvaluationRecords, ExecutorRecords, PersistError, PersistResult, RunnerLease, StressRecords,
    StudyRecords, StudyStore,
};

use crate::error::StoreError;
use crate::lock::RunnerLock;
use crate::records::{
    ClusteringRow, EvaluationRow, ExecutorRow, GenerationRow, NewClustering, NewDesignSet,
    NewEvaluation, NewGeneration, NewStressResult, NewStudy, SlurmTaskRow, SlurmTaskState,
    StressKey, StressResultRow, StudyProgress, StudyRow, StudyState,
};
use crate::store::Store;

impl From<StoreError> for PersistError {
    fn from(e: StoreError) -> Self {
        PersistError::new(e)
    }
}

/// So that code returning `StudyError` can use `?` on the store's own methods.
impl From<StoreError> for StudyError {
    fn from(e: StoreError) -> Self {
        StudyError::Store(e.into())
    }
}

impl StudyRecords for Store {
    fn create_study(
        &mut self,
        design_set: &NewDesignSet,
        clustering: &NewClustering,
        study: &NewStudy,
    ) -> PersistResult<i64> {
        Ok(Store::create_study(self, design_set, clustering, study)?)
    }
    fn study(&self, id: i64) -> PersistResult<StudyRow> {
        Ok(Store::study(self, id)?)
    }
    fn mark_running(&self, id: i64, pid: u32) -> PersistResult<()> {
        Ok(Store::mark_running(self, id, pid)?)
    }
    fn set_state(&self, id: i64, state: StudyState, error: Option<&str>) -> PersistResult<()> {
        Ok(Store::set_state(self, id, state, error)?)
    }
    fn set_finish_reason(&self, id: i64, reason: &str) -> PersistResult<()> {
        Ok(Store::set_finish_reason(self, id, reason)?)
    }
    fn stop_requested(&self, id: i64) -> PersistResult<bool> {
        Ok(Store::stop_requested(self, id)?)
    }
    fn fix_reference_point(&self, id: i64, point: [f64; 2]) -> PersistResult<[f64; 2]> {
        Ok(Store::fix_reference_point(self, id, point)?)
    }
    fn progress(&self, id: i64) -> PersistResult<StudyProgress> {
        Ok(Store::progress(self, id)?)
    }
    fn clustering(&self, id: i64) -> PersistResult<ClusteringRow> {
        Ok(Store::clustering(self, id)?)
    }
}

impl EvaluationRecords for Store {
    fn insert_evaluation(&mut self, evaluation: &NewEvaluation) -> PersistResult<i64> {
        Ok(Store::insert_evaluation(self, evaluation)?)
    }
    fn evaluations(&self, study: i64) -> PersistResult<Vec<EvaluationRow>> {
        Ok(Store::evaluations(self, study)?)
    }
    fn generation_evaluations(
        &self,
        study: i64,
        generation: u64,
    ) -> PersistResult<Vec<EvaluationRow>> {
        Ok(Store::generation_evaluations(self, study, generation)?)
    }
    fn evaluation(&self, id: i64) -> PersistResult<EvaluationRow> {
        Ok(Store::evaluation(self, id)?)
    }
    fn close_generation(&self, generation: &NewGeneration) -> PersistResult<bool> {
        Ok(Store::close_generation(self, generation)?)
    }
    fn generations(&self, study: i64) -> PersistResult<Vec<GenerationRow>> {
        Ok(Store::generations(self, study)?)
    }
    fn put_flight_log(&self, evaluation: i64, format: &str, data: &[u8]) -> PersistResult<()> {
        Ok(Store::put_flight_log(self, evaluation, format, data)?)
    }
    fn flight_log(&self, evaluation: i64) -> PersistResult<Option<(String, Vec<u8>)>> {
        Ok(Store::flight_log(self, evaluation)?)
    }
    fn record_submission(&self, study: i64, child: u64, genes_json: &str) -> PersistResult<()> {
        Ok(Store::record_submission(self, study, child, genes_json)?)
    }
    fn submissions(&self, study: i64) -> PersistResult<Vec<(u64, String)>> {
        Ok(Store::submissions(self, study)?)
    }
}

impl ExecutorRecords for Store {
    fn set_executor(&self, study: i64, executor: &ExecutorRow) -> PersistResult<()> {
        Ok(Store::set_executor(self, study, executor)?)
    }
    fn executor(&self, study: i64) -> PersistResult<Option<ExecutorRow>> {
        Ok(Store::executor(self, study)?)
    }
    fn define_slurm_tasks(
        &mut self,
        study: i64,
        generation: u64,
        chunks: &[(u32, Vec<usize>)],
    ) -> PersistResult<()> {
        Ok(Store::define_slurm_tasks(self, study, generation, chunks)?)
    }
    fn record_slurm_submission(
        &mut self,
        study: i64,
        generation: u64,
        chunks: &[u32],
        job_id: &str,
    ) -> PersistResult<()> {
        Ok(Store::record_slurm_submission(
            self, study, generation, chunks, job_id,
        )?)
    }
    fn update_slurm_task(
        &self,
        study: i64,
        generation: u64,
        chunk: u32,
        state: SlurmTaskState,
        slurm_state: Option<&str>,
        failed: bool,
    ) -> PersistResult<()> {
        Ok(Store::update_slurm_task(
            self,
            study,
            generation,
            chunk,
            state,
            slurm_state,
            failed,
        )?)
    }
    fn slurm_tasks(&self, study: i64, generation: Option<u64>) -> PersistResult<Vec<SlurmTaskRow>> {
        Ok(Store::slurm_tasks(self, study, generation)?)
    }
}

impl StressRecords for Store {
    fn insert_stress_result(&self, result: &NewStressResult) -> PersistResult<(i64, bool)> {
        Ok(Store::insert_stress_result(self, result)?)
    }
    fn stress_result(&self, key: &StressKey) -> PersistResult<Option<StressResultRow>> {
        Ok(Store::stress_result(self, key)?)
    }
    fn stress_results(&self, study: i64, evaluation: i64) -> PersistResult<Vec<StressResultRow>> {
        Ok(Store::stress_results(self, study, evaluation)?)
    }
}

impl StudyStore for Store {
    fn location(&self) -> &Path {
        self.path()
    }
}

impl RunnerLease for RunnerLock {
    fn covers(&self, location: &Path) -> bool {
        self.path() == RunnerLock::path_for(location)
    }
    fn describe(&self) -> String {
        format!("the runner lock {}", self.path().display())
    }
}
