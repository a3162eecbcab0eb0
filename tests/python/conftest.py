import signal
import sys
from pathlib import Path

# ground_truth.py and friends are the tests' own helpers.
sys.path.insert(0, str(Path(__file__).parent))

ROOT = Path(__file__).resolve().parents[2]

# Several tests Ctrl-C a bridge (SIGINT) as a user would. A shell without job
# control starts a background job with SIGINT ignored, and an ignored signal
# stays ignored across exec: the bridges the tests start would then never
# see it. Restore the default here, so that children start as from a terminal.
signal.signal(signal.SIGINT, signal.default_int_handler)


def stderr_on_a_terminal(cmd: list[str], cwd: Path, timeout: float = 60) -> tuple[int, bytes]:
    """Runs cmd with its stderr on a pseudo-terminal; (exit code, what it wrote there)."""
    import os
    import pty
    import subprocess
    master, slave = pty.openpty()
    proc = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.DEVNULL, stderr=slave)
    os.close(slave)
    out = b""
    while True:
        try:
            chunk = os.read(master, 4096)
        except OSError:   # EIO: the last writer has closed the slave
            break
        if not chunk:
            break
        out += chunk
    proc.wait(timeout=timeout)
    os.close(master)
    return proc.returncode, out
