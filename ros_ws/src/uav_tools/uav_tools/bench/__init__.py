"""The benchmarks behind ``uav_bench``: one module per subcommand (``--help`` lists them)."""
