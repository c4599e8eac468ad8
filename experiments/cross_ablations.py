"""The comparison's cross-ablations (:mod:`jaxauv.study.cross_ablations`, whose help lists them).

    python experiments/cross_ablations.py --scenario 4v2 --summary-dir results/summary
"""

from jaxauv.study.cross_ablations import main

if __name__ == "__main__":
    main()
