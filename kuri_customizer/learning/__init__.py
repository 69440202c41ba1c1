"""The learning layer: CLEA feature models, their training, embeddings and preference models.

    from kuri_customizer.learning.features.embeddings import library_embeddings
    refs, feats = library_embeddings(data_dir, lib, "kinetic")     # (N, d), cached
    from kuri_customizer.learning.features.pipeline import train_model       # `kuri-customizer train`
    from kuri_customizer.learning.features.worker import BackgroundTrainer   # personal fine-tuning

Nothing is imported here, so importing the package does not load torch.
"""
