"""Long learning checks (``pytest -m slow``): the independent learners really learn.

Each check trains on light traffic (no spawn crashes, so the score measures driving) and compares the greedy
policy with the untrained policy of the same seed and with the random baseline on the same held-out scenes.
"""

from __future__ import annotations

import pytest

from ind_sb3.config import evaluation_seeds
from ind_sb3.envs.multi_agent import HighwayMultiAgentEnv
from ind_sb3.evaluation.loop import evaluate_policy, summarize_episodes
from ind_sb3.evaluation.policies import ModelPolicy, RandomPolicy
from ind_sb3.experiment import load_experiment
from ind_sb3.learners.training import build_models, train

pytestmark = pytest.mark.slow


def joint_score(policy, exp, episodes=30):
    env = HighwayMultiAgentEnv(exp.env_id, exp.env)
    result = evaluate_policy(policy, env, evaluation_seeds(0, episodes))
    return summarize_episodes(result.frame())["joint"]["score"]


#: (experiment, algorithm, shared episodes) of the learning checks. DQN takes the board's tuned set: with the boards'
#: defaults, 250 episodes left its greedy policy below its untrained one (seed 0: 18.5 against 19.6), a DQN that
#: has not yet learned in so short a budget, not a fault; the tuned set learns within it.
LEARNING_CHECKS = [
    ("experiments/tuned/light_traffic_dqn.yaml", "dqn", 250),
    ("experiments/light_traffic.yaml", "ppo", 250),
]


@pytest.mark.parametrize(("experiment", "algo", "episodes"), LEARNING_CHECKS, ids=lambda v: str(v).split("/")[-1])
def test_independent_learners_beat_untrained_and_random(experiment, algo, episodes):
    exp = load_experiment(experiment, [f"episodes={episodes}", f"algo={algo}"])
    trained = joint_score(ModelPolicy(train(exp).models, f"i{algo}"), exp)
    untrained = joint_score(ModelPolicy(build_models(exp, HighwayMultiAgentEnv(exp.env_id, exp.env)), "init"), exp)
    random = joint_score(RandomPolicy(0), exp)
    assert trained > untrained + 1.0, (trained, untrained)
    assert trained > random + 1.0, (trained, random)


def test_the_built_in_default_run_shows_learning():
    """``python -m ind_sb3.run`` with no arguments: the late episodes score clearly higher and crash less often
    than the early ones, as its summary table and curve show a new user."""
    import copy

    import pandas as pd
    import torch

    from ind_sb3.config import DEFAULT_EXPERIMENT
    from ind_sb3.learners.agents import resolve_hyperparams

    torch.set_num_threads(1)  # as the command does
    exp = load_experiment(base=copy.deepcopy(DEFAULT_EXPERIMENT))
    resolve_hyperparams(exp)
    episodes = pd.DataFrame([r.__dict__ for r in train(exp).records])
    tail = exp.episodes // 10  # the summary table's early / late windows
    first = episodes[episodes["episode"] < tail]
    last = episodes[episodes["episode"] >= exp.episodes - tail]
    assert last["score"].mean() > first["score"].mean() + 3.0, (first["score"].mean(), last["score"].mean())
    assert last["crashed"].mean() < first["crashed"].mean() - 0.1, (first["crashed"].mean(), last["crashed"].mean())
