use rule trial_template as trial_spiral with:
    output:
        trace=trace_pattern("spiral"),
    log:
        trial_log("spiral"),
    params:
        strategy="spiral",
        settings=trial_settings("spiral"),
        fit=trial_fit_mode("spiral"),
        plugin="",
