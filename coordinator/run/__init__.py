"""One local run of a scenario: the runner, its error metrics, the files it writes (summary.json,
trace.csv, run.rrd), and how an interrupted run still leaves them."""
