-- What the authors' public scripts measured, recomputed from our traces
-- (docs/algorithm.md "Compatibility metrics" and defects D3, D4, D10), one row per trial:
--   * error curve: RMSE over the cells not yet visited (D3), column rmse_unvisited;
--   * distance: the sum of SQUARED step lengths, sqrt((dx^2 + dy^2)^2) (D4);
--   * convergence (D10): e0 = the curve's maximum; at least 10 values must lie in the
--     bottom 5 % of its range; the settle index is then the first model whose tail
--     (from it to the second-to-last model; the last value is excluded) stays within
--     +-2 % of that tail's mean.
-- Every combination with our own definitions is here too, so that a claim can be
-- recomputed under any of them (src/gpal/studies/paper/values.py, script_definitions): at the
-- scripts' index our Euclidean distance (compat_distance_euclid) and our all-cell RMSE
-- (compat_rmse_true); at OUR settle index (metrics.samples_to_converge) the squared-step
-- distance (distance_sq_at_converge) and the unvisited-cell RMSE
-- (rmse_unvisited_at_converge); compat_fraction is compat_samples over the surface's cells.
CREATE OR REPLACE TABLE compat_metrics AS
WITH steps AS (
    SELECT surface, strategy, horizon, seed, step, rmse_unvisited AS e, rmse_true,
           distance_cum, distance_sq_cum
    FROM trace_steps
),
models AS (
    SELECT *,
           row_number() OVER trial - 1 AS k,
           count(*) OVER whole AS n_models,
           max(e) OVER whole AS e_max,
           min(e) OVER whole AS e_min
    FROM steps
    WHERE e IS NOT NULL
    WINDOW trial AS (PARTITION BY surface, strategy, horizon, seed ORDER BY step),
           whole AS (PARTITION BY surface, strategy, horizon, seed)
),
tails AS (
    SELECT *,
           avg(e) OVER tail AS tail_mean,
           max(e) OVER tail AS tail_max,
           min(e) OVER tail AS tail_min
    FROM models
    WHERE k < n_models - 1
    WINDOW tail AS (
        PARTITION BY surface, strategy, horizon, seed ORDER BY k
        ROWS BETWEEN CURRENT ROW AND UNBOUNDED FOLLOWING
    )
),
bottom AS (
    SELECT surface, strategy, horizon, seed,
           count(*) FILTER (WHERE e <= e_min + 0.05 * (e_max - e_min)) AS n_bottom
    FROM models
    GROUP BY surface, strategy, horizon, seed
),
settled AS (
    SELECT surface, strategy, horizon, seed, min(k) AS k_settle
    FROM tails
    WHERE tail_max <= 1.02 * tail_mean AND tail_min >= 0.98 * tail_mean
    GROUP BY surface, strategy, horizon, seed
)
SELECT b.surface, b.strategy, b.horizon, b.seed,
       coalesce(b.n_bottom >= 10 AND s.k_settle IS NOT NULL, false) AS compat_converged,
       CASE WHEN b.n_bottom >= 10 THEN m.step + 1 END               AS compat_samples,
       CASE WHEN b.n_bottom >= 10 THEN m.distance_sq_cum END        AS compat_distance,
       CASE WHEN b.n_bottom >= 10 THEN m.e END                      AS compat_rmse,
       CASE WHEN b.n_bottom >= 10 THEN (m.step + 1) / f.cells END   AS compat_fraction,
       CASE WHEN b.n_bottom >= 10 THEN m.distance_cum END           AS compat_distance_euclid,
       CASE WHEN b.n_bottom >= 10 THEN m.rmse_true END              AS compat_rmse_true,
       ours.distance_sq_cum                                         AS distance_sq_at_converge,
       ours.e                                                       AS rmse_unvisited_at_converge
FROM bottom b
LEFT JOIN settled s USING (surface, strategy, horizon, seed)
LEFT JOIN models m
       ON m.surface = b.surface AND m.strategy = b.strategy AND m.horizon = b.horizon
      AND m.seed = b.seed AND m.k = s.k_settle
LEFT JOIN surfaces f ON f.surface = b.surface
LEFT JOIN metrics g
       ON g.surface = b.surface AND g.strategy = b.strategy AND g.horizon = b.horizon
      AND g.seed = b.seed
LEFT JOIN steps ours
       ON ours.surface = b.surface AND ours.strategy = b.strategy AND ours.horizon = b.horizon
      AND ours.seed = b.seed AND ours.step = g.samples_to_converge - 1
ORDER BY b.surface, b.strategy, b.horizon, b.seed;
