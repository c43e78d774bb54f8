use rule trial_template as trial_boustrophedon with:
    output:
        trace=trace_pattern("boustrophedon"),
    log:
        trial_log("boustrophedon"),
    params:
        strategy="boustrophedon",
        settings=trial_settings("boustrophedon"),
        fit=trial_fit_mode("boustrophedon"),
        plugin="",
