"""Helpers for tests that run stlc in a child process."""

import signal


def default_sigint() -> None:
    """``preexec_fn``: Ctrl-C's default action in the child. A shell's background job (a CI
    script started with ``&``) ignores SIGINT, its children inherit that, and Python then
    installs no KeyboardInterrupt handler: the Ctrl-C tests would test nothing."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
