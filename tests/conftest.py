import sys
from pathlib import Path

# tests/reference.py is imported as a plain module by the parity tests.
sys.path.insert(0, str(Path(__file__).parent))
