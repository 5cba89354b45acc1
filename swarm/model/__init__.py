"""The pure model layer: numpy only, no bus, no I/O.

The same functions serve the distributed processes, the tests and the
in-process reference run that a distributed run must match bit for bit.
"""
