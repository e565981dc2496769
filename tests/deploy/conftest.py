"""Deploy test fixtures: the helpers module on the path (tests import it by name)."""

from __future__ import annotations

import os
import sys

sys.path.insert(0, os.path.dirname(__file__))
