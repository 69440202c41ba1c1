import sys

from kuri_customizer.cli import main

sys.exit(main())
