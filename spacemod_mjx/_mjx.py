"""MJX, imported once. Its optional warp backend prints a notice to stdout when
warp is not installed; that would corrupt machine-readable output, so the
import happens with stdout captured."""

import contextlib
import io

with contextlib.redirect_stdout(io.StringIO()):
    from mujoco import mjx  # noqa: F401
