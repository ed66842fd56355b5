"""What machine made a number: the CPU, the BLAS libraries (vendor, version, kernel, threads)
and NumPy's SIMD dispatch, for every artifact's provenance and for the keys of the stages whose
payloads they move.

OpenBLAS picks its kernel at load time from the CPU (``OPENBLAS_CORETYPE`` overrides it), and
NumPy dispatches its loops on the CPU's SIMD features (``NPY_DISABLE_CPU_FEATURES`` turns some
off): both change how sums round, and an optimiser such as SLSQP amplifies a last-bit change
into a different local optimum (docs/machines.md).
"""

from __future__ import annotations

import functools
import platform


@functools.lru_cache(maxsize=1)
def cpu_model() -> str:
    """The CPU's model name (/proc/cpuinfo on Linux, else platform.processor())."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def blas_libraries() -> list[dict]:
    """Each loaded BLAS (NumPy's and SciPy's are separate copies): vendor, version, kernel
    (OpenBLAS's architecture) and the threads it runs now."""
    from threadpoolctl import threadpool_info

    import numpy  # noqa: F401  (loads NumPy's BLAS)
    import scipy.linalg  # noqa: F401  (loads SciPy's own)

    # sorted: which copy a process loads first is import order, not machine
    return sorted(({"vendor": i.get("internal_api"), "version": i.get("version"),
                    "kernel": i.get("architecture"), "threads": i.get("num_threads"),
                    "library": i.get("prefix")}
                   for i in threadpool_info()
                   if i.get("user_api") == "blas" and not _vendored_elsewhere(i.get("filepath"))),
                  key=lambda b: (str(b["library"]), str(b["version"])))


# Wheels vendor their shared libraries in a "<package>.libs" folder beside the package. A BLAS
# vendored by a package other than NumPy and SciPy (SCS, which cvxpy loads, brings OpenBLAS
# 0.3.15 with its own kernel choice) computes none of our numbers (the SDPs run in Clarabel,
# which has no BLAS), yet loaded or not it would change the machine record, and with it the
# keys and the worker check, by import order alone. A BLAS outside any such folder (a system
# or conda library NumPy links to) is kept.
_OURS = ("numpy.libs", "scipy.libs", "numpy", "scipy")


def _vendored_elsewhere(path) -> bool:
    from pathlib import Path

    folder = Path(str(path or "")).parent.name
    return folder.endswith(".libs") and folder not in _OURS


@functools.lru_cache(maxsize=1)
def numpy_simd() -> dict:
    """NumPy's SIMD: the baseline it was built for and the dispatched features in use here."""
    try:
        from numpy._core._multiarray_umath import (__cpu_baseline__, __cpu_dispatch__,
                                                   __cpu_features__)
    except ImportError:  # NumPy < 2
        from numpy.core._multiarray_umath import (__cpu_baseline__, __cpu_dispatch__,
                                                  __cpu_features__)
    return {"baseline": list(__cpu_baseline__),
            "dispatched": [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]}


def blas_kernels() -> list[str]:
    """The kernel of each loaded BLAS, e.g. ['Haswell', 'Haswell'] (vendor where none is named)."""
    return [str(b["kernel"] or b["vendor"]) for b in blas_libraries()]


def record(threads: int | None = None) -> dict:
    """The machine part of meta.json's ``versions``."""
    return {"cpu": cpu_model(), "blas": blas_libraries(), "numpy_simd": numpy_simd(),
            "threads": threads}


# The machine factors a stage may declare (Stage.machine_factors) because they move its payload.
FACTORS = ("blas", "numpy_simd")


@functools.lru_cache(maxsize=None)
def key_factors(names: tuple[str, ...]) -> dict:
    """The part of a key that ties a stage's artifact to the machine factors ``names`` (a subset
    of FACTORS): ``blas``, each loaded BLAS as "vendor version kernel"; ``numpy_simd``, the
    SIMD targets NumPy dispatches to. {} for no factor, so such keys are those of before.

    Raises
    ------
    ValueError
        On a name outside FACTORS.
    """
    unknown = sorted(set(names) - set(FACTORS))
    if unknown:
        raise ValueError(f"unknown machine factors {unknown}; known: {list(FACTORS)}")
    out: dict = {}
    if "blas" in names:
        out["blas"] = sorted({f"{b['vendor']} {b['version']} {b['kernel']}"
                              for b in blas_libraries()})
    if "numpy_simd" in names:
        out["numpy_simd"] = numpy_simd()["dispatched"]
    return out
