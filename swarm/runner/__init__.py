"""Running a swarm: the distributed launch, the in-process run, their outputs."""
