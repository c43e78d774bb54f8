use rule trial_template as trial_gpal with:
    output:
        trace=trace_pattern("gpal"),
    log:
        trial_log("gpal"),
    params:
        strategy="gpal",
        settings=trial_settings("gpal"),
        fit=trial_fit_mode("gpal"),
        plugin="",
