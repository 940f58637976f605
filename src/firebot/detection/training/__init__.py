"""Training the detector's networks: window sets (``data``), the classifier (``train``), the box
refiner (``refine``). ``firebot detector train``."""
