"""The radiance field of nerase: a voxel grid over contracted space, trained by CPU kernels.

``kernels``: numba ray marching, compositing and analytic backward; ``grid``: the field object
(parameters, optimiser, occupancy, resolution changes, checkpoints); ``torch_field``: the same
field in PyTorch (the CUDA path, and the kernels' reference); ``compositing``: the reference
volume compositor (torch); ``appearance``: per-image colour codes; ``losses``: the training
losses; ``train``: the training loop with presets, held-out evaluation and the
accuracy-versus-time log; ``render``: rendering a trained field from any camera.
"""
