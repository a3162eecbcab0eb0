"""A Ctrl-C while a command line's libraries load (numpy, the C library,
about 0.4 s) ends the program with one line, not a traceback out of an
import. Each entry point calls quiet_until_loaded() before its imports and
the function it returns after them; its own handling takes over then."""
from __future__ import annotations

import os
import signal
from typing import Any, Callable


def quiet_until_loaded(name: str) -> Callable[[], None]:
    """Installs the quiet handler where SIGINT still has Python's default
    (not ignored, not someone else's, the main thread); returns what puts
    the default back."""
    def quit_early(signum: int, frame: Any) -> None:
        os.write(2, f"{name}: interrupted; nothing written\n".encode())
        os._exit(130)

    if signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        return lambda: None
    try:
        signal.signal(signal.SIGINT, quit_early)
    except ValueError:      # imported outside the main thread
        return lambda: None

    def loaded() -> None:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    return loaded
