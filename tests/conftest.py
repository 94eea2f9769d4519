import os
from pathlib import Path

# Tests run on the CPU with deterministic XLA; keep thread pools small on 2 cores.
os.environ.setdefault("JAX_PLATFORMS", "cpu")

# MJX programs take a minute to compile on a 2-core CPU, and several tests compile
# the same one (the same env or trainer shapes in another Runner or subprocess): a
# persistent compilation cache, one per xdist worker (inherited by subprocesses),
# compiles each once. Keyed by the program and the jax version, so it never serves a
# stale executable; `.pytest_cache` is ignored by git.
_worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
_cache = Path(__file__).resolve().parents[1] / ".pytest_cache" / f"jax-{_worker}"
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(_cache))
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "1")
