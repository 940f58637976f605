"""The paper's gait experiment: one joint, 13 angle states, tabular Q-learning (``qlearning``),
the experiment (``experiment``) and ``firebot gait paper`` (``cli``)."""
