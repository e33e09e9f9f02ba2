"""Children that a test interrupts with SIGINT, as Ctrl-C would."""

import signal
import subprocess


def _default_sigint():
    # A shell without job control starts background commands with SIGINT ignored, and an
    # ignored signal stays ignored across exec: Python then installs no KeyboardInterrupt
    # handler. The child gets the default disposition back, as a terminal's process has.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def interruptible(cmd, **kwargs):
    """`subprocess.Popen(cmd, **kwargs)` with text pipes for stdout and stderr, whose child
    starts with SIGINT at its default disposition, whatever the test runner's is."""
    return subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_sigint,
        **kwargs,
    )
