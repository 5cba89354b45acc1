"""``swarm sweep`` and ``swarm.sweep``: a grid of runs over any axes of a config.

One code path serves the command line and the Python API:

- :mod:`.axes`: what may vary (the built-in axes, any dotted config key) and how
  a value list is read from a flag or checked from Python;
- :mod:`.grid`: the points the axes span and every point's config, all checked
  before anything runs;
- :mod:`.execute`: one run of a point (in this process, in a worker process, or
  ``swarm up`` as a child for a distributed run), to its row;
- :mod:`.table`: the rows, the summary by grid point, the CSV files and the table;
- :mod:`.figure`: ``sweep.png``;
- :mod:`.engine`: the whole sweep, and its console view for ``swarm sweep``.
"""
