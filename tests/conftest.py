import os

# Tests run on the CPU with deterministic XLA; keep thread pools small on 2 cores.
os.environ.setdefault("JAX_PLATFORMS", "cpu")
