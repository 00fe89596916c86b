"""Scenarios and harnesses shared by the tests, the benchmarks and the demo (pure Python).

- :mod:`sphere_harness.robots`: the robots of the repository's ``config/`` files.
- :mod:`sphere_harness.closed_loop`: open and closed loop on the robustness scenarios.
- :mod:`sphere_harness.paper_slalom`: the paper's slalom from its closed form (5.10).
- :mod:`sphere_harness.processes`: timing and stopping node processes.
"""
