"""The behavior library: builtin sources, imported collections, search and summaries.

from kuri_customizer.library import open_library
lib = open_library(data_dir)            # builds the builtin catalog on first use
hits = lib.search("look left", modality="kinetic", limit=10)
data = lib.load(hits[0].ref)            # KineticData, trajectory (T, 3) radians
"""

from kuri_customizer.library.build import clone_data_dir, open_library
from kuri_customizer.library.catalog import Library, ProgressCallback

__all__ = ["Library", "ProgressCallback", "clone_data_dir", "open_library"]
