"""Score saved policies and the MIM and SCFM baselines on every maneuver (see
flapmav_env.study.evaluation); the same as ``flapmav evaluate``.

    python training/evaluate.py --policy training/policies/study --seeds 0 1 2 3 4 --out training/results/evaluation
"""

import sys

from flapmav_env.cli import main

if __name__ == "__main__":
    sys.exit(main(["evaluate", *sys.argv[1:]]))
