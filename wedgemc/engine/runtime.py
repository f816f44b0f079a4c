"""The one place that starts Taichi (``ti.init`` once per process).

Importing wedgemc never starts Taichi; the first engine call does, with ``f64`` as the
default float, ``fast_math`` off (event location needs IEEE ``sqrt``/``exp``) and the
architecture asked for. Asking later for another architecture in the same process is
an error, because ``ti.init`` again would reset every compiled kernel and field.
"""

from __future__ import annotations

import contextlib
import os
import sys
import threading

from wedgemc.errors import ConfigError, WedgemcError

ARCHS = ("cpu", "cuda")
_lock = threading.Lock()
_started: str | None = None


def ensure_taichi(arch: str = "cpu", cpu_threads: int = 0):
    """Start Taichi once for this process and return the ``taichi`` module.

    Parameters
    ----------
    arch
        ``"cpu"`` (default) or ``"cuda"``. CUDA that is not available is a clear error.
    cpu_threads
        Threads of the CPU backend; 0 uses all cores (or ``WEDGEMC_CPU_THREADS``).
    """
    global _started
    if arch not in ARCHS:
        raise ConfigError("execution.arch", arch, "one of 'cpu', 'cuda'")
    with _lock:
        # Taichi prints a banner on import and a line at init; keep stdout clean (--json).
        os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "false")
        import taichi as ti

        if _started is not None:
            if _started != arch:
                raise WedgemcError(
                    f"Taichi already runs on {_started!r} in this process; it cannot switch to {arch!r} "
                    "(start a new process to change `execution.arch`)")
            return ti
        threads = cpu_threads or int(os.environ.get("WEDGEMC_CPU_THREADS", "0") or 0)
        options = dict(default_fp=ti.f64, default_ip=ti.i32, fast_math=False, log_level=ti.ERROR,
                       offline_cache=True)
        with contextlib.redirect_stdout(sys.stderr):
            if arch == "cpu":
                if threads > 0:
                    options["cpu_max_num_threads"] = threads
                ti.init(arch=ti.cpu, **options)
            else:
                ti.init(arch=ti.cuda, **options)
        if arch == "cuda" and ti.lang.impl.current_cfg().arch != ti.cuda:
            raise WedgemcError("`execution.arch` = 'cuda' was asked for, but no CUDA device is available "
                                   "(Taichi fell back to the CPU); use arch = 'cpu'")
        _started = arch
        return ti


def started_arch() -> str | None:
    """The architecture Taichi runs on in this process, or ``None`` before the first call."""
    return _started
