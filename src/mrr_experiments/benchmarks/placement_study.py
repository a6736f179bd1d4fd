"""Thesis 5.4.2 as the thesis did it: the joint torques along the door's arc, per waist start.

The command line of :mod:`mrr_experiments.placement_study` (what the walk computes and reports
is described there)::

    ./mrr exec -- python src/mrr_experiments/benchmarks/placement_study.py [-o DIR]
        [--assembly NAME ...] [--waist-start-deg DEG ...] [--pull-force N] [--target-deg DEG]
"""

from __future__ import annotations

import sys

from mrr_experiments.placement_study import main

if __name__ == "__main__":
    sys.exit(main())
