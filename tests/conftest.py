import os
from pathlib import Path

# Tests run on the CPU with deterministic XLA; keep thread pools small on 2 cores.
os.environ.setdefault("JAX_PLATFORMS", "cpu")

# MJX programs take a minute to compile on a 2-core CPU, and several tests compile
# the same one (the same env or trainer shapes in another Runner, test file or
# subprocess): a persistent compilation cache compiles each once. One folder for the
# session: the xdist workers and their subprocesses inherit the controller's
# environment. Keyed by the program and the jax version, so it never serves a stale
# executable (an entry read while another process writes it fails to load, and is
# compiled again); `.pytest_cache` is ignored by git.
_cache = Path(__file__).resolve().parents[1] / ".pytest_cache" / "jax"
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(_cache))
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "1")

# Compile time, not run time, dominates the tests (a G1 step takes ~28 s to compile
# and milliseconds to run at test sizes). XLA's cheaper CPU pipeline compiles it in
# ~12 s and the suite in about two thirds of the time. The programs mean the same;
# floats differ from an optimised build at rounding level, so no test may rely on
# bits that only one compiler setting gives. Set XLA_FLAGS to test another build.
os.environ.setdefault(
    "XLA_FLAGS", "--xla_backend_optimization_level=0 --xla_llvm_disable_expensive_passes=true"
    " --xla_cpu_use_fusion_emitters=false")


# The test files' seconds on the 2-core CPU (`make test` on a clean clone, two workers, a
# fresh compilation cache, 2026-12-24; `--durations=0` summed per file). `make test` hands
# each xdist worker one file at a time in collection order (--dist loadfile
# --no-loadscope-reorder), so the longest files go first and the short ones fill the end:
# both workers finish together (longest-processing-time scheduling). A file not listed
# counts as a medium one.
MODULE_SECONDS = {
    "test_g1_filter.py": 332, "test_reference.py": 192, "test_transfer.py": 89,
    "test_sharding.py": 87, "test_g1_env.py": 67, "test_lambda_curriculum.py": 60,
    "test_render.py": 50, "test_experiments_cli.py": 50, "test_motions.py": 45,
    "test_ppo.py": 32, "test_pipeline.py": 27, "test_checkpoint.py": 22,
    "test_sweep_vmap.py": 20, "test_filters.py": 19, "test_g1_model.py": 11,
    "test_export.py": 7, "test_sweep_g1.py": 6, "test_start_sampling.py": 5,
}
UNLISTED_MODULE_SECONDS = 30


def pytest_collection_modifyitems(items):
    seconds = lambda item: MODULE_SECONDS.get(item.path.name, UNLISTED_MODULE_SECONDS)
    items.sort(key=lambda item: -seconds(item))  # stable: a file's tests keep their order
