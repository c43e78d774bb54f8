-- Every trace row's per-trial running sums that more than one table needs, beside the
-- columns they are read with: distance_sq_cum is the sum of SQUARED step lengths up to
-- and including the step (the authors' scripts' distance, docs/algorithm.md D4).
CREATE OR REPLACE VIEW trace_steps AS
SELECT surface, strategy, horizon, seed, step, rmse_unvisited, rmse_true, distance_cum,
       sum(distance * distance) OVER (
           PARTITION BY surface, strategy, horizon, seed ORDER BY step
       ) AS distance_sq_cum
FROM traces;
