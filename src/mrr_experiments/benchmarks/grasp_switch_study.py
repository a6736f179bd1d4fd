"""The knob force at the grasp, at the switch to the pull's TORQUE and through the breakaway.

The command line of :mod:`mrr_experiments.grasp_switch_study` (what it runs and reports is
described there)::

    ./mrr exec -- python src/mrr_experiments/benchmarks/grasp_switch_study.py \
        [--waist-start-deg DEG]
"""

from __future__ import annotations

import sys

from mrr_experiments.grasp_switch_study import main

if __name__ == "__main__":
    sys.exit(main())
