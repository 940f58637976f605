"""The simulated hexapod: MuJoCo model (MJCF in ``assets/``), physics accessors, Gymnasium envs."""
