"""The fault report (``dpm-ros bench faults``): every bad-input and failure case of issue [F], run
the way a user meets it — hostile files through the CLI and the nodes, stamps, bursts, signals and
dead nodes over the real lockstep graph — each with what was expected, what was observed, message
counts, wall time, peak RSS and a verdict.

``hostile`` builds the hostile files (also used by the tests), ``measure`` runs one command with a
wall-time and RSS watch, ``file_cases`` / ``graph_cases`` are the cases, ``report`` writes JSON and
Markdown.  No ROS import outside ``graph_cases``.
"""
