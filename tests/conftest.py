"""Test-session set-up shared by every test file."""

import signal


def _default_sigint():
    # A process started in the background by a non-interactive shell (as CI runners and
    # `nohup cmd &` do) inherits SIGINT ignored, and Python then installs no
    # KeyboardInterrupt handler: the Ctrl-C tests would see nothing. Restore it here, and
    # in the children the tests start (SIG_DFL before exec: Python installs its own).
    signal.signal(signal.SIGINT, signal.default_int_handler)


def sigint_default_in_child():
    """preexec_fn for subprocesses that a test will interrupt with SIGINT."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


_default_sigint()
