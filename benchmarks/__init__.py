"""Benchmarks of ind_sb3: observation, env step, memory of training, coordinator overhead.

Run them all with ``python -m benchmarks [--quick]``, or one with ``python benchmarks/bench_<name>.py``.
"""
