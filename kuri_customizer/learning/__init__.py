"""The learning layer, two halves on a common base (docs/architecture.md, "Layers"):

- :mod:`kuri_customizer.learning.features`: feature learning (CLEA feature models, their
  training, embeddings, the shipped models);
- :mod:`kuri_customizer.learning.preference`: preference learning (reward models, queries,
  suggestions, priors), on those features;
- :mod:`kuri_customizer.learning.study`: the study's files, which both halves read.

Nothing is imported here, so importing the package does not load torch.
"""
