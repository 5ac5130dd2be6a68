"""Where jobs run: benchmark cells and tuning workers on local processes (the default) or on a Ray cluster.

The jobs are seeded, not scheduled: the same cell gives the same row wherever it runs. Whatever the backend, the
driver (the command you started) is the only writer of leaderboards and run folders.
"""
