use rule trial_template as trial_gpal_disk with:
    output:
        trace=trace_pattern("gpal_disk"),
    log:
        trial_log("gpal_disk"),
    params:
        strategy="gpal_disk",
        settings=trial_settings("gpal_disk"),
        fit=trial_fit_mode("gpal_disk"),
        plugin="",
