"""The simulation: highway-env as a per-agent PettingZoo env, its scenarios, and faster identical highway-env code.

* :mod:`ind_sb3.envs.multi_agent`: :class:`HighwayMultiAgentEnv` / :func:`make_env`, the ParallelEnv that steps
  the simulation and asks the scenario for each agent's signals.
* :mod:`ind_sb3.envs.scenarios`: the scenario registry, one module per highway-env traffic situation.
* :mod:`ind_sb3.envs.observation`, :mod:`ind_sb3.envs.fast_sim`: the Kinematics observation and the simulation
  step, bit-identical to highway-env's and several times faster, each guarded against a changed highway-env.
"""
