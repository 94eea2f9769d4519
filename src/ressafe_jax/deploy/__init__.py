"""Deployable exports of trained policies (NumPy arrays, ONNX)."""
