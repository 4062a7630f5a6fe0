"""Where the tests find the checkout."""

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent  # the repository's root
