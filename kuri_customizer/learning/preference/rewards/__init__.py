"""Reward models over behavior features: linear Bayesian (SMC posterior) and neural (ensemble).

from kuri_customizer.learning.preference.rewards import ChoiceEvidence, LinearBayesReward
belief = LinearBayesReward(16, rng=np.random.default_rng(0))
belief.update(ChoiceEvidence(features[[3, 8, 9]], chosen=1))     # or chosen=None: "none of these"
belief.expected_reward(features), belief.uncertainty(features)
"""

from kuri_customizer.learning.preference.rewards.evidence import (
    DEFAULT_RANKING_MODE,
    RANKING_MODES,
    ChoiceEvidence,
    ChoiceFactor,
    Evidence,
    ExplorationEvidence,
    FactorTable,
    PreferenceEvidence,
    RankingEvidence,
    RankingMode,
    choice_log_probs,
    choice_probs,
    factors_of,
)
from kuri_customizer.learning.preference.rewards.linear import LinearBayesReward
from kuri_customizer.learning.preference.rewards.neural import NeuralReward

__all__ = [
    "DEFAULT_RANKING_MODE",
    "RANKING_MODES",
    "ChoiceEvidence",
    "ChoiceFactor",
    "Evidence",
    "ExplorationEvidence",
    "FactorTable",
    "LinearBayesReward",
    "NeuralReward",
    "PreferenceEvidence",
    "RankingEvidence",
    "RankingMode",
    "choice_log_probs",
    "choice_probs",
    "factors_of",
]
