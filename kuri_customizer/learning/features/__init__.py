"""Feature learning: what a behavior looks, sounds or moves like, as a vector.

Public surface (nothing is imported here, so importing the package does not load torch):

    from kuri_customizer.learning.features.embeddings import library_embeddings
    refs, feats = library_embeddings(data_dir, lib, "kinetic")    # (N, d), cached
    from kuri_customizer.learning.features.pipeline import train_model   # `kuri-customizer train`
    from kuri_customizer.learning.features.worker import BackgroundTrainer  # personal fine-tuning
    from kuri_customizer.learning.features.train import TrainConfig, train  # CLEA and baselines
    from kuri_customizer.learning.features.tagfeatures import hybrid_features  # [content | tags]
    from kuri_customizer.learning.features.shipped import shipped_features   # the shipped models

Inside: the model inputs (``inputs``), encoders and feature models (``encoders``, ``models``),
the CLEA losses and triplets (``losses``, ``triplets``, ``listwise``), the training sets
(``data``: the study's and the users' explorations), the pretrained and shipped models
(``pretrained``, ``shipped``, ``shipped/``), the text model and the signal words
(``textmodel``, ``signal_words``). It uses :mod:`kuri_customizer.learning.study` and never
:mod:`kuri_customizer.learning.preference`.
"""
