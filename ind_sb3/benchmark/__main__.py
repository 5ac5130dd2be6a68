"""``python -m ind_sb3.benchmark`` (:mod:`ind_sb3.benchmark.cli`)."""

import signal

from ind_sb3.benchmark.cli import main

if __name__ == "__main__":
    # Ctrl-C (SIGINT) stops the matrix cleanly however the command was started: Python leaves a SIGINT that the
    # parent ignores (a shell's background job, a CI runner) ignored, and the cells would then run to their end.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    raise SystemExit(main())
