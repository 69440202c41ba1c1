"""Reward models over behavior features: linear Bayesian (SMC posterior) and neural (ensemble).

from kuri_customizer.learning.rewards import Choice, LinearBayesReward
belief = LinearBayesReward(16, rng=np.random.default_rng(0))
belief.update(Choice(features[[3, 8, 9]], chosen=1))     # or chosen=None: "none of these"
belief.expected_reward(features), belief.uncertainty(features)
"""

from kuri_customizer.learning.rewards.evidence import (
    DEFAULT_RANKING_MODE,
    RANKING_MODES,
    Choice,
    ChoiceFactor,
    Evidence,
    Exploration,
    FactorTable,
    Preference,
    Ranking,
    RankingMode,
    choice_log_probs,
    choice_probs,
    factors_of,
)
from kuri_customizer.learning.rewards.linear import LinearBayesReward
from kuri_customizer.learning.rewards.neural import NeuralReward

__all__ = [
    "DEFAULT_RANKING_MODE",
    "RANKING_MODES",
    "Choice",
    "ChoiceFactor",
    "Evidence",
    "Exploration",
    "FactorTable",
    "LinearBayesReward",
    "NeuralReward",
    "Preference",
    "Ranking",
    "RankingMode",
    "choice_log_probs",
    "choice_probs",
    "factors_of",
]
