"""Beyond the paper: whole-body gaits. ``generator`` (phase gaits, support patterns) →
``kinematics`` (leg IK) → ``walker`` (runs them on the physics) → ``metrics``; ``whole_body``
(Q-learning over support patterns), ``recovery`` (stuck monitor, re-learning), ``terrain``
(faults), ``cli`` (``firebot gait learn | reference | recover``)."""
