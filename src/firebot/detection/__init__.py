"""Detection: the CNN face (survivor) detector.

Runtime: ``cnn`` (the networks, safetensors I/O), ``windows`` (the paper's 130×150 window grid,
shared-convolution scoring), ``boxes`` (IoU, NMS, offsets), ``refine`` (the box refiner),
``detector`` (pyramid → proposals → scores → refine → NMS), ``weights/``, ``cli``. Beside it and
never imported by it: ``training/`` (window sets, training, the refiner's training) and
``evaluation/`` (datasets, AP, classical cascades, composites, the noise experiment).

Importing this package loads nothing heavy; ``firebot.detection.detector`` loads torch.
"""
