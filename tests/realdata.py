"""Where the real robot recordings are: ``shared/data/real`` beside the repository."""

from pathlib import Path

REAL = Path(__file__).resolve().parents[2] / "shared" / "data" / "real"
