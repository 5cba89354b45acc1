"""swarm: leader-follower robot formations as a real distributed system.

Reproduces Manuel, İnanç, Erten, "Control of mobile robot formations using
A-star algorithm and artificial potential fields", J. Mechatronics Electr.
Power Veh. Technol. 12 (2021) 57-67.
"""

__version__ = "0.1.0"
