"""Preference learning: what one person wants a signal to be, from their answers.

Public surface (nothing is imported here; :mod:`.rewards` re-exports its models):

    from kuri_customizer.learning.preference.suggest import Suggester, default_suggester
    from kuri_customizer.learning.preference.providers import library_features_provider
    from kuri_customizer.learning.preference.rewards import LinearBayesReward, NeuralReward
    from kuri_customizer.learning.preference.queries import select_query
    from kuri_customizer.learning.preference.priors import default_prior   # the cold start
    from kuri_customizer.learning.preference.protocols import SuggesterSurface  # the app's view

Inside: reward models and their evidence (``rewards/``), query selection (``queries``),
suggestions (``suggest``, the features they rank on ``providers``, ``diversity``,
``whole_signal``), their explanations (``explain``)
and the signal priors (``priors``). It learns on the features of
:mod:`kuri_customizer.learning.features` and reads :mod:`kuri_customizer.learning.study`.
"""
