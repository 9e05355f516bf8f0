"""The synthetic exploration physics: objects, materials, contact, audio and sensor models.

This is the world's physics core. It sits below :mod:`tactilecli.drivers` (the simulated driver
computes its signals here) and imports nothing above it; what drives a capture (the benchmark
builder, the task scenes) lives in :mod:`tactilecli.scenes`.
"""
