"""
The project's tools: benchmarks, result tables and figures, diagnostics, the soak, recipes.

Four executables: ``uav_bench`` (the benchmarks, ``uav_tools.bench``), ``uav_results``
(the result tables, figures and diagnostics, ``uav_tools.results``), ``uav_soak`` and
``uav_train_scenario``. The tools import the project's packages; none of those imports them.
``uav_tools.harness`` holds what the benchmarks share.
"""
