"""Seeing survivors: visible + thermal Kalman fusion and the CNN face detector."""
