"""Learning and measuring gaits: the paper's tabular Q-learning, reference gaits, gait metrics."""
