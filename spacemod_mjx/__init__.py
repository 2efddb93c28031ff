"""spacemod_mjx: evolve space modular robots and train their pursuit controllers with MuJoCo MJX."""

import os as _os

__version__ = "0.1.0"

# XLA's CPU backend can wedge (every thread asleep, 0% CPU, forever) when its
# multi-threaded Eigen pool runs our nested population x environment vmaps:
# measured with jax 0.10.2 on a 2-core machine, where `spacemod evolve --preset
# smoke` hung in its first training call and finished in 2 min 40 s with the
# pool off. Other projects report the same wedge on vmap graphs. The flag only
# concerns the CPU backend; it must be set before JAX starts its backend, so it
# is set on import, unless the user already chose a value.
if "xla_cpu_multi_thread_eigen" not in _os.environ.get("XLA_FLAGS", ""):
    _os.environ["XLA_FLAGS"] = (_os.environ.get("XLA_FLAGS", "") + " --xla_cpu_multi_thread_eigen=false").strip()

# MuJoCo picks its OpenGL backend when it is first imported. Without a display
# its default (GLFW) cannot render, while EGL renders off-screen both through
# Mesa on CPU machines and through the NVIDIA driver; so headless Linux gets
# EGL, where the library exists and the user has not chosen a backend.
if _os.sys.platform.startswith("linux") and not _os.environ.get("DISPLAY") and "MUJOCO_GL" not in _os.environ:
    import ctypes.util as _cu

    if _cu.find_library("EGL"):
        _os.environ["MUJOCO_GL"] = "egl"
