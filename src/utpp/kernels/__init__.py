"""Compiled scalar kernels of the closed loop (numba): roads, steering laws, vehicle, noise,
random numbers, estimator, metrics. Each formula exists once, here; the public objects
validate their input and hand over to these functions."""
