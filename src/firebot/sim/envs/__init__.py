"""Gymnasium environments of the hexapod (registered by :func:`firebot.sim.registration.register_all`)."""
