"""Evaluating detectors: AP (``metrics``), datasets, methods, classical cascades, composites, the
noise experiment, and ``firebot detector evaluate | noise`` (``cli``)."""
