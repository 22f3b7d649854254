"""Private helpers of ``benchmarks/accuracy.py``: the shared noisy records, the metrics, the peers.

``records``: the test records every method classifies (one seeded stream per protocol, setting
and draw) and the peers' noisy training copies. ``metrics``: calibration error, reliability bins
and the smallest set of classes holding a given probability. ``classical``: scikit-learn peers
on the log-power features. ``npe``: neural posterior estimation with sbi.
"""
