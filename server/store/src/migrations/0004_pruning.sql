-- Exact pruning (jc_study::pruning): an offspring flight stopped because it could not survive
-- selection keeps its running lower bounds and flown time instead of objectives. All NULL for
-- evaluations that were flown in full (every row written before this migration).
ALTER TABLE evaluations ADD COLUMN pruned_mse_total_m2 REAL;
ALTER TABLE evaluations ADD COLUMN pruned_energy_j REAL;
ALTER TABLE evaluations ADD COLUMN pruned_flown_s REAL;
