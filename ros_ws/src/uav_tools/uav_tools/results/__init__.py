"""The result tables, figures and diagnostics behind ``uav_results`` (``--help`` lists them)."""
