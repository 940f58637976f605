"""Fusion: one registered visible + thermal pair → one fused image (the paper's Kalman filter).

Runtime: ``kalman`` (the paper's per-pixel filter, ``kalman_fuse``; ``KalmanFusionStream`` for
video), ``baselines`` (the classical methods it is compared with), ``methods`` (every method by
name). Evaluation beside it: ``metrics`` (VIFB's metrics), ``bench``, ``stream_eval``, ``cli``.
"""
