import sys
from pathlib import Path

# ground_truth.py and friends are the tests' own helpers.
sys.path.insert(0, str(Path(__file__).parent))

ROOT = Path(__file__).resolve().parents[2]
