use rule trial_template as trial_spiral_thinned with:
    output:
        trace=trace_pattern("spiral_thinned"),
    log:
        trial_log("spiral_thinned"),
    params:
        strategy="spiral_thinned",
        settings=trial_settings("spiral_thinned"),
        fit=trial_fit_mode("spiral_thinned"),
        plugin="",
