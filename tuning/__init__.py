"""Optuna tuning of ind_sb3's independent learners: search spaces (:mod:`tuning.spaces`) and study outputs.

The tuning driver is ``python -m ind_sb3.tune``; study outputs go to ``tuning/studies/<study>/`` by default.
"""
