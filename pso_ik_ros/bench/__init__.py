"""The benchmarks: nothing outside this package imports it (it imports the core and the node side).

    pso-ik-bench           paper   the paper's tables and figures (:mod:`.paper`)
    pso-ik-bench peers     peers   other IK solvers on the same targets (:mod:`.peers`)
    pso-ik-bench paths     paths   the Path planner against per-pose solves (:mod:`.paths`)
    pso-ik-latency         latency the node's round trip against an rclpy echo (:mod:`.latency`)
    pso-ik-stress          stress  fuzz, load and memory benches of the node (:mod:`.stress`)

:mod:`.cli` dispatches ``pso-ik-bench``; :mod:`.common` holds what several benches share.
"""
