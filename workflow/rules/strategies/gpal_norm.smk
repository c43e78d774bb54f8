use rule trial_template as trial_gpal_norm with:
    output:
        trace=trace_pattern("gpal_norm"),
    log:
        trial_log("gpal_norm"),
    params:
        strategy="gpal_norm",
        settings=trial_settings("gpal_norm"),
        fit=trial_fit_mode("gpal_norm"),
        plugin="",
