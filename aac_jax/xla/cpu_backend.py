"""How aac_jax starts JAX's CPU backend: tuned XLA flags and one intra-op worker thread.

Two measured reasons (docs/cpu-backend.md):

* XNNPACK and multi-threaded Eigen slow our many small matmuls down;
* with the default intra-op pool (one worker per core), XLA:CPU (jaxlib 0.10.1 and
  0.10.2) sometimes never completes an execution of the training program: every
  thread parks and the result is never ready.  With one worker it ran clean and
  faster in the same reproducer.

The pool is sized from the process's CPU affinity when the backend starts, so
:func:`start` narrows the affinity to one core, starts the backend, then gives
every thread its full affinity back: one worker, free to run on any core.

Nothing here runs at import, and no library call runs it: entry points (the CLI's ``main``, the
experiments, the test suite's conftest, a user's script) call :func:`configure`, public as
``aac_jax.configure_cpu()``, before JAX starts a backend.  The Python API's training calls
(``make_train``) change nothing; on a CPU left unconfigured they warn once, naming that call
(:func:`warn_unconfigured`).  :func:`configure` does nothing when an accelerator plugin is
installed or requested, when the backend is already running, or when
``AAC_JAX_CPU_BACKEND=default`` is set.
"""

from __future__ import annotations

import importlib.util
import os
import warnings

FLAGS = ("--xla_cpu_use_xnnpack=false", "--xla_cpu_multi_thread_eigen=false")
ISA = "AVX2"
"""The x86 instruction set XLA:CPU generates code for (``--xla_cpu_max_isa``): one for every x86
machine that has it, so a run repeats across CPU models instead of following each one's widest
vector unit (docs/cpu-backend.md measures the difference)."""
PORTABLE = (
    f"--xla_cpu_max_isa={ISA}",
    "--xla_cpu_prefer_vector_width=256",
    "--xla_cpu_enable_platform_dependent_math=false",
)
"""What pins the arithmetic on x86: the instruction set, the vector width, and math functions
(exp, tanh, log) built the same way on every CPU rather than from each one's own features."""


ISA_ENV = "AAC_JAX_CPU_ISA"
"""Set to ``native`` to lift the pin (XLA:CPU then builds for the machine's widest vector unit)."""
ISA_SETTINGS = ("avx2", "native")
"""What ``AAC_JAX_CPU_ISA`` may say (any case): ``avx2`` (the pin, as when it is unset) or ``native``."""


def isa_setting(environ=os.environ) -> str:
    """``AAC_JAX_CPU_ISA`` as a run records it: "avx2" (unset: the pin) or "native"; anything else
    is refused, where it once meant the pin silently (``AVX512``, ``bogus``, `` native``)."""
    value = environ.get(ISA_ENV)
    if value is None or value == "":
        return "avx2"
    if value.lower() not in ISA_SETTINGS:
        from aac_jax.errors import BadInput

        raise BadInput(
            f"{ISA_ENV}={value!r} is not a setting: native lifts the pin of XLA:CPU's instruction set, avx2 (or "
            "leaving it unset) keeps it (docs/cpu-backend.md)"
        )
    return value.lower()


def flags(environ=os.environ) -> tuple[str, ...]:
    """Our XLA:CPU flags: :data:`FLAGS`, and the instruction set pinned to :data:`ISA` on x86
    (unless ``AAC_JAX_CPU_ISA=native``)."""
    import platform

    x86 = platform.machine().lower() in ("x86_64", "amd64")
    pinned = x86 and isa_setting(environ) != "native"
    return FLAGS + (PORTABLE if pinned else ())


OPT_OUT = "AAC_JAX_CPU_BACKEND"
_ACCELERATOR_PLUGINS = (
    "jax_cuda12_plugin",
    "jax_cuda13_plugin",
    "jax_rocm60_plugin",
    "jax_rocm7_plugin",
    "libtpu",
    "jax_plugins.xla_cuda12",
    "jax_plugins.xla_cuda13",
)


def _opted_out() -> bool:
    # a multi-process run (JAX_COORDINATOR_ADDRESS) must start the backends after jax.distributed
    return (
        os.environ.get(OPT_OUT, "").lower() == "default"
        or bool(os.environ.get("AAC_JAX_KEEP_XLA_FLAGS"))
        or bool(os.environ.get("JAX_COORDINATOR_ADDRESS"))
    )


def accelerator_expected() -> bool:
    """True when JAX will (or may) use a GPU or TPU in this process."""
    platforms = os.environ.get("JAX_PLATFORMS", "").lower()
    if platforms:
        return any(p.strip() not in ("", "cpu") for p in platforms.split(","))
    for name in _ACCELERATOR_PLUGINS:
        try:
            if importlib.util.find_spec(name) is not None:
                return True
        except (ImportError, ValueError):
            continue
    return False


def add_flags(environ=os.environ) -> str:
    """Append our XLA:CPU flags to XLA_FLAGS, keeping any the user set."""
    given = environ.get("XLA_FLAGS", "")
    for flag in flags(environ):
        if flag.split("=")[0] not in given:
            given = (given + " " + flag).strip()
    environ["XLA_FLAGS"] = given
    return given


def _set_all_threads(mask) -> None:
    for tid in os.listdir("/proc/self/task"):
        try:
            os.sched_setaffinity(int(tid), mask)
        except OSError:  # a thread that ended meanwhile
            pass


def start() -> bool:
    """Start JAX's CPU backend with one intra-op worker; True if this call did it."""
    if _opted_out() or accelerator_expected() or not hasattr(os, "sched_setaffinity"):
        return False
    from aac_jax import adapters

    if adapters.backends_started():
        return False
    import jax

    mask = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {min(mask)})
    try:
        jax.devices()
    finally:
        _set_all_threads(mask)
    return True


def configure() -> bool:
    """Add our XLA:CPU flags and start the CPU backend with one intra-op worker; True if it started it.

    Called after JAX has started its backends it can do neither, so it changes nothing and warns
    (unless an earlier call, or the user's own flags, set the process up already)."""
    if _opted_out():
        return False
    from aac_jax import adapters

    if adapters.backends_started():
        if not configured() and not accelerator_expected():
            warnings.warn(
                "aac_jax.configure_cpu() came after JAX started its CPU backend, so its XLA:CPU flags and its "
                "one-worker start cannot take effect and nothing was changed: call it first, before any JAX "
                "work (docs/cpu-backend.md)",
                RuntimeWarning,
                stacklevel=2,
            )
        return False
    add_flags()
    return start()


def configured(environ=os.environ) -> bool:
    """Whether :func:`configure` set this process up (its flags, or the user's own values of them, are in ``XLA_FLAGS``)."""
    return all(flag.split("=")[0] in environ.get("XLA_FLAGS", "") for flag in flags(environ))


def warn_unconfigured() -> bool:
    """What the Python API's training calls do about the CPU backend: nothing to the process, and
    one warning (per process) when training is headed for a CPU that :func:`configure` has not set
    up.  True when it warned."""
    if _opted_out() or accelerator_expected() or configured():
        return False
    warnings.warn(
        "aac_jax.configure_cpu() was not called before this training on a CPU: on JAX's default CPU set-up "
        "training may hang (docs/cpu-backend.md). Call aac_jax.configure_cpu() first, before any JAX work "
        "(the CLI does), or set AAC_JAX_CPU_BACKEND=default to silence this.",
        RuntimeWarning,
        stacklevel=1,  # one place, so Python's default filter shows it once per process
    )
    return True


def cpu_model() -> dict:
    """The host CPU as a run's record gives it: its model name, architecture and the vector
    instruction sets XLA:CPU may use (from /proc/cpuinfo where there is one)."""
    import platform

    model, flags = platform.processor() or "", set()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                key, _, value = line.partition(":")
                if key.strip() == "model name" and not model:
                    model = value.strip()
                elif key.strip() in ("flags", "Features") and not flags:
                    flags = set(value.split())
    except OSError:
        pass
    isa = [
        name for name in ("sse4_2", "avx", "avx2", "avx512f", "avx512_bf16", "amx_tile", "neon", "sve") if name in flags
    ]
    return {"model": model, "machine": platform.machine(), "vector_isa": isa}


def intra_op_workers() -> int:
    """Threads of XLA:CPU's intra-op pool in this process (for tests and diagnostics)."""
    count = 0
    for tid in os.listdir("/proc/self/task"):
        try:
            with open(f"/proc/self/task/{tid}/comm") as f:
                count += f.read().strip() == "tf_XLAEigen"
        except OSError:
            pass
    return count
