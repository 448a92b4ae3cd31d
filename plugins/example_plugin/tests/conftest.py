"""The package's tests import it from its source folder, installed or not."""

import sys
from pathlib import Path

PACKAGE = str(Path(__file__).resolve().parents[1])
if PACKAGE not in sys.path:
    sys.path.insert(0, PACKAGE)
