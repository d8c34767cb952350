"""Linear algebra whose result does not depend on the machine's load or core count.

The numpy and scipy wheels bring OpenBLAS (0.3.30 / 0.3.31, pthreads). A multi-threaded OpenBLAS call gives
other last bits with another number of threads, and these OpenBLAS versions hand the parts of a call to
whichever thread is free, so on a loaded machine the same call can come out as the single-threaded one: the
friction identification of the same bag gave a mean |error| of 1.9939191093 N in one process and
1.9939190203 N in another under load (the optimiser then takes another path: 1276 or 1423 evaluations), and
the flexible frame's reduced model (eigenvectors, static solutions) differs in the last bits between 1 and 2
BLAS threads. Computations whose numbers must be the same in every process (building the model, the
identification) run inside `single_threaded_blas()`: one BLAS thread, so the result depends only on the
inputs and the BLAS kernels of the CPU (see README, "Reproducibility", for those).
"""
from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator

_lock = threading.Lock()
_depth = 0
_limiter = None
_controller = None


def _blas_controller():
    global _controller
    if _controller is None:
        import numpy  # noqa: F401  (their OpenBLAS libraries must be loaded to be found)
        import scipy.linalg  # noqa: F401
        from threadpoolctl import ThreadpoolController

        _controller = ThreadpoolController()
    return _controller


@contextlib.contextmanager
def single_threaded_blas() -> Iterator[None]:
    """BLAS limited to one thread inside (nestable, from any thread: the limit is process-wide while any
    caller is inside; the previous limits come back when the last one leaves)."""
    global _depth, _limiter
    with _lock:
        if _depth == 0:
            _limiter = _blas_controller().limit(limits=1, user_api="blas")
        _depth += 1
    try:
        yield
    finally:
        with _lock:
            _depth -= 1
            if _depth == 0 and _limiter is not None:
                _limiter.restore_original_limits()
                _limiter = None


# Reproducible mode (solver.reproducible): the BLAS kernels pinned to a core type every x86-64 CPU runs, before
# numpy loads them (OpenBLAS reads the variable once). This OpenBLAS reports that core as "Katmai".
REPRODUCIBLE_ENVIRONMENT = {"OPENBLAS_CORETYPE": "Prescott"}
PINNED_BLAS_ARCHITECTURES = {"prescott", "katmai"}


def reproducibility_problems() -> list[str]:
    """What keeps this process from bitwise-reproducible model runs (empty: nothing). The compiled kernels are
    strict IEEE on every CPU (no fastmath, model/flexible_frame.py) and the BLAS runs single-threaded
    (single_threaded_blas); what remains is the BLAS kernel choice, which follows the CPU unless pinned."""
    import os

    problems = []
    wanted = REPRODUCIBLE_ENVIRONMENT["OPENBLAS_CORETYPE"]
    core = os.environ.get("OPENBLAS_CORETYPE", "")
    if core.lower() != wanted.lower():
        problems.append(f"OPENBLAS_CORETYPE is {core or 'unset'}: the BLAS kernels of the model set-up follow the "
                        f"CPU; start the process with OPENBLAS_CORETYPE={wanted}")
    else:
        loaded = sorted({str(b.get("architecture")) for b in machine_blas()})
        if any(a.lower() not in PINNED_BLAS_ARCHITECTURES for a in loaded):
            problems.append(f"the loaded BLAS kernels are {', '.join(loaded)}: OPENBLAS_CORETYPE={wanted} was set "
                            "after numpy loaded them; set it before the process starts")
    return problems


def machine_blas() -> list[dict]:
    return [{"architecture": i.get("architecture"), "threads": int(i["num_threads"]), "version": i.get("version")}
            for i in _blas_controller().select(user_api="blas").info()]


def blas_threads() -> list[int]:
    """The current thread limit of each loaded BLAS library (for reports and tests)."""
    return [int(info["num_threads"]) for info in _blas_controller().select(user_api="blas").info()]


def machine() -> dict:
    """What a speed or reproducibility figure depends on: CPU model, cores, the CPU numba compiles for, the
    BLAS kernels and threads of the loaded OpenBLAS libraries."""
    import os
    import platform

    model = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    import numba
    from llvmlite import binding

    features = binding.get_host_cpu_features()
    blas = machine_blas()
    return {"cpu": model, "cores": os.cpu_count(), "host_cpu": binding.get_host_cpu_name(),
            "avx512f": bool(features.get("avx512f", False)), "fma": bool(features.get("fma", False)),
            "numba_cpu": numba.config.CPU_NAME or "host", "numba": numba.__version__, "blas": blas}


def describe_machine(info: dict | None = None) -> str:
    info = info or machine()
    blas = ", ".join(f"{b['architecture']} x{b['threads']}" for b in info["blas"]) or "none found"
    return (f"{info['cpu']}, {info['cores']} cores ({info['host_cpu']}, AVX-512 {'yes' if info['avx512f'] else 'no'}); "
            f"numba {info['numba']} compiling for {info['numba_cpu']}; OpenBLAS kernels {blas}")


def effective_sample_count(residuals, max_lag: int = 5000) -> float:
    """N / tau with the integrated autocorrelation time tau = 1 + 2 sum rho_k, summed until rho_k first
    drops below 0.05 (Sokal's window). Filtered, oversampled residuals are far from independent. (Here, below
    identify/ and compare/, as both use it: the uncertainty of a fit and the noise floor of an error.)"""
    import numpy as np

    r = residuals - residuals.mean()
    n = r.size
    denom = float(np.dot(r, r))
    if n < 3 or denom == 0.0:
        return float(n)
    size = 1 << int(np.ceil(np.log2(2 * n)))
    spec = np.fft.rfft(r, size)
    acf = np.fft.irfft(spec * np.conj(spec), size)[: min(max_lag, n)] / denom
    below = np.nonzero(acf < 0.05)[0]
    window = int(below[0]) if below.size else acf.size
    tau = max(1.0, 1.0 + 2.0 * float(np.sum(acf[1:window])))
    return n / tau
