"""Leaving the training loop: ONNX export, shipped-policy export, videos, the live viewer."""
