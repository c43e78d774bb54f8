use rule trial_template as trial_gpal_jump with:
    output:
        trace=trace_pattern("gpal_jump"),
    log:
        trial_log("gpal_jump"),
    params:
        strategy="gpal_jump",
        settings=trial_settings("gpal_jump"),
        fit=trial_fit_mode("gpal_jump"),
        plugin="",
