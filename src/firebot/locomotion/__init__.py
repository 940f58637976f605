"""Locomotion: ``paper/`` (the paper's one-joint Q-learning experiment) and ``gaits/`` (whole-body
gaits, metrics, re-learning when stranded)."""
