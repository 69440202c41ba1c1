"""kuri-customizer: personalize how a Mayfield Kuri signals idle, searching, has_item and has_info.

The package is layered (see docs/architecture.md): ``library`` (behaviors), ``robot`` (model,
simulation, player), ``store`` (SQLite), ``learning`` (CLEA features, rewards, suggestions),
``app`` (viser), ``export`` (bundles, robot-side player), ``evaluation`` (the paper's metrics).
"""

__version__ = "0.1.0"
