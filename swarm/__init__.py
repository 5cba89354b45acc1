"""swarm: leader-follower robot formations as a real distributed system.

Reproduces Manuel, İnanç, Erten, "Control of mobile robot formations using
A-star algorithm and artificial potential fields", J. Mechatronics Electr.
Power Veh. Technol. 12 (2021) 57-67.
"""

__version__ = "0.1.0"

#: The Python API (swarm/api.py, docs/api.md), imported when first used: ``import
#: swarm`` stays cheap for the command line, which reads only ``__version__``.
_API = ("ConfigError", "Result", "RunTimeout", "SweepTable", "load_config", "run", "sweep")
__all__ = ["__version__", *_API]


def __getattr__(name: str) -> object:
    if name in _API:
        from swarm import api

        return getattr(api, name)
    raise AttributeError(f"module 'swarm' has no attribute {name!r}")
