"""Harnesses the tests and the benchmarks share; not part of the installed package.

- :mod:`tests.harness.headless`: a viser page without a browser (raw websocket).
- :mod:`tests.harness.pagewaves`: many headless pages in waves against one AppServer.
- :mod:`tests.harness.fuzz_media`: seeded hostile media files for the importers.
- :mod:`tests.harness.bundle_fuzz`: seeded corruptions of an export bundle.
- :mod:`tests.harness.crashtest`: a scripted session SIGKILLed at random moments
  (``python -m tests.harness.crashtest child DB ACKS SEED`` from the repository root).

Benchmarks put the repository root on ``sys.path`` to import them.
"""
