-- The follow-up study's metrics (Akemoto et al., "Cost-Aware Query Policies in Active
-- Learning for Efficient Autonomous Robotic Exploration", arXiv 2411.00137), one row per
-- trial, from the same traces as every other table. With e_i the global RMSE against
-- the truth of the i-th model (e_0 the first, at n0 samples; e_f the last):
--   e_c    = e_f + 0.02 (e_0 - e_f)                      RMSE upon convergence
--   e_n    = e_c / (max truth - min truth)               NRMSE over the surface's truth
--   i_c    = samples at argmin_i |e_i - e_c| / budget    (the earliest such model on ties)
--   d_c    = distance travelled until then / (x_max - x_min), Euclidean steps;
--   d_c_sq = the same with the scripts' squared steps (docs/algorithm.md D4);
--   e_dc   = e_n d_c (e_dc_sq = e_n d_c_sq),  e_ic = e_n i_c.
-- The budget is the trial's (trials.budget), x_max - x_min the side of the surface's
-- grid along x1 (surface_cells).
CREATE OR REPLACE VIEW followup_metrics AS
WITH steps AS (
    SELECT surface, strategy, horizon, seed, step, rmse_true AS e, distance_cum,
           distance_sq_cum
    FROM trace_steps
),
models AS (
    SELECT *,
           first_value(e) OVER whole AS e_0,
           last_value(e) OVER whole AS e_f
    FROM steps
    WHERE e IS NOT NULL
    WINDOW whole AS (
        PARTITION BY surface, strategy, horizon, seed ORDER BY step
        ROWS BETWEEN UNBOUNDED PRECEDING AND UNBOUNDED FOLLOWING
    )
),
closest AS (
    SELECT *,
           e_f + 0.02 * (e_0 - e_f) AS e_c,
           row_number() OVER (
               PARTITION BY surface, strategy, horizon, seed
               ORDER BY abs(e - (e_f + 0.02 * (e_0 - e_f))), step
           ) AS closeness
    FROM models
),
sides AS (
    SELECT surface, max(x1) - min(x1) AS side FROM surface_cells GROUP BY surface
),
scaled AS (
    SELECT c.surface, c.strategy, c.horizon, c.seed, t.budget,
           c.e_0, c.e_f, c.e_c,
           c.e_c / (f.truth_max - f.truth_min) AS e_n,
           c.step + 1                          AS samples_c,
           (c.step + 1) / t.budget             AS i_c,
           c.distance_cum / s.side             AS d_c,
           c.distance_sq_cum / s.side          AS d_c_sq
    FROM closest c
    JOIN trials t USING (surface, strategy, horizon, seed)
    JOIN surfaces f USING (surface)
    JOIN sides s USING (surface)
    WHERE c.closeness = 1
)
SELECT *, e_n * d_c AS e_dc, e_n * d_c_sq AS e_dc_sq, e_n * i_c AS e_ic
FROM scaled
ORDER BY surface, strategy, horizon, seed;
