"""The one place that starts Taichi (``ti.init`` once per process).

Importing wedgemc never starts Taichi; the first engine call does, with ``f64`` as the
default float, ``fast_math`` off (event location needs IEEE ``sqrt``/``exp``) and the
architecture asked for. Asking later for another architecture in the same process is
an error, because ``ti.init`` again would reset every compiled kernel and field.
"""

from __future__ import annotations

import atexit
import contextlib
import io
import os
import threading

from wedgemc.errors import ConfigError, WedgemcError

ARCHS = ("cpu", "cuda")
_lock = threading.Lock()
_started: str | None = None


def quiet_taichi_environment() -> None:
    """Keep Taichi silent, before it is first imported: no version banner on import, and no
    "Graphical python shell detected" log line when ``sys.stdout`` is wrapped (pytest,
    ``--json``): wedgemc's kernels never ``print``, so Taichi's print buffer is not needed."""
    os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "false")
    os.environ.setdefault("TI_ENABLE_PYBUF", "0")


quiet_taichi_environment()  # at import: the kernel modules import this module before taichi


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
        quiet_taichi_environment()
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
        # ti.init prints "[Taichi] Starting on arch=..." on stdout: not wedgemc's output (--json, --quiet).
        with contextlib.redirect_stdout(io.StringIO()):
            if arch == "cpu":
                if threads > 0:
                    options["cpu_max_num_threads"] = threads
                ti.init(arch=ti.cpu, **options)
            else:
                ti.init(arch=ti.cuda, **options)
        if arch == "cuda" and ti.lang.impl.current_cfg().arch != ti.cuda:
            raise ConfigError("execution.arch", "cuda", "'cpu' on this machine: no CUDA device is available "
                              "to Taichi", "Use --arch cpu (or execution.arch = 'cpu'), or run on a machine "
                              "with an NVIDIA GPU and its driver.")
        _started = arch
        atexit.register(_finalize_taichi, ti)
        return ti


def _finalize_taichi(ti) -> None:
    """Finalize Taichi's program at exit (``ti.reset``): that is when Taichi writes the kernels it
    compiled to its offline cache. Done here, as an exit handler, so that a process that skips the
    interpreter's tear-down (:func:`wedgemc.cli.console_main`) keeps its compilation for the next run."""
    global _started
    _started = None
    try:
        ti.reset()
    except Exception:  # at exit: nothing is left to report it to, and the results are already written
        pass


def started_arch() -> str | None:
    """The architecture Taichi runs on in this process, or ``None`` before the first call."""
    return _started
