-- One row per surface x strategy x horizon: trial count, convergence rate, and the
-- median and interquartile range of each metric (convergence metrics over converged
-- trials only, since a trial that never settles has none). distinct_runs counts the
-- trials that differ in their final RMSE or distance: a fixed path on a noiseless surface
-- gives one run, whatever the number of seeds.
CREATE OR REPLACE TABLE summary AS
SELECT
    surface,
    strategy,
    horizon,
    count(*)                                            AS trials,
    count(DISTINCT (final_rmse, distance_total))        AS distinct_runs,
    count(*) FILTER (WHERE converged)                   AS converged_trials,
    avg(CASE WHEN converged THEN 1.0 ELSE 0.0 END)      AS convergence_rate,
    median(samples_to_converge)                         AS samples_median,
    quantile_cont(samples_to_converge, 0.25)            AS samples_q25,
    quantile_cont(samples_to_converge, 0.75)            AS samples_q75,
    median(fraction_to_converge)                        AS fraction_median,
    median(distance_to_converge)                        AS distance_median,
    quantile_cont(distance_to_converge, 0.25)           AS distance_q25,
    quantile_cont(distance_to_converge, 0.75)           AS distance_q75,
    median(rmse_at_converge)                            AS rmse_median,
    quantile_cont(rmse_at_converge, 0.25)               AS rmse_q25,
    quantile_cont(rmse_at_converge, 0.75)               AS rmse_q75,
    median(final_rmse)                                  AS final_rmse_median,
    quantile_cont(final_rmse, 0.25)                     AS final_rmse_q25,
    quantile_cont(final_rmse, 0.75)                     AS final_rmse_q75,
    median(e0_over_ef)                                  AS e0_over_ef_median,
    quantile_cont(e0_over_ef, 0.25)                     AS e0_over_ef_q25,
    quantile_cont(e0_over_ef, 0.75)                     AS e0_over_ef_q75,
    median(min_error)                                   AS min_error_median,
    quantile_cont(min_error, 0.25)                      AS min_error_q25,
    quantile_cont(min_error, 0.75)                      AS min_error_q75,
    avg(CASE WHEN found_minimum THEN 1.0 ELSE 0.0 END)  AS found_minimum_rate,
    avg(CASE WHEN loo_converged = converged THEN 1.0 ELSE 0.0 END) AS loo_agreement_rate
FROM metrics
GROUP BY surface, strategy, horizon
ORDER BY surface, strategy, horizon;
