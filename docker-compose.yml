# exp7 as containers: a zenohd router and one container per role, every one
# `swarm node ROLE configs/exp7.toml --run exp7 --connect tcp/router:7447`.
#   docker compose up --build     (the log lands in ./runs/exp7.mcap)
# The same entry points run on separate hosts: point --connect at the router.
x-node: &node
  build: .
  image: swarm:latest
  depends_on: [router]
  restart: "no"

services:
  router:
    # the same zenoh minor version as the Python package (pyproject.toml pins both;
    # tests/unit/test_compose.py checks it). No published port: an open router on
    # the host's network would let anyone there drive the robots (docs/security.md).
    image: eclipse/zenoh:1.10.2
    command: ["--no-multicast-scouting", "-l", "tcp/0.0.0.0:7447"]

  world:
    <<: *node
    command: ["node", "world", "configs/exp7.toml", "--run", "exp7", "--connect", "tcp/router:7447", "--expect", "leader/leader", "--expect", "follower/f1", "--expect", "follower/f2", "--expect", "follower/f3", "--expect", "follower/f4", "--expect", "recorder/recorder"]

  planner:
    <<: *node
    command: ["node", "planner", "configs/exp7.toml", "--run", "exp7", "--connect", "tcp/router:7447"]

  leader:
    <<: *node
    command: ["node", "leader", "configs/exp7.toml", "--run", "exp7", "--connect", "tcp/router:7447", "--robot", "leader"]

  f1:
    <<: *node
    command: ["node", "follower", "configs/exp7.toml", "--run", "exp7", "--connect", "tcp/router:7447", "--robot", "f1"]

  f2:
    <<: *node
    command: ["node", "follower", "configs/exp7.toml", "--run", "exp7", "--connect", "tcp/router:7447", "--robot", "f2"]

  f3:
    <<: *node
    command: ["node", "follower", "configs/exp7.toml", "--run", "exp7", "--connect", "tcp/router:7447", "--robot", "f3"]

  f4:
    <<: *node
    command: ["node", "follower", "configs/exp7.toml", "--run", "exp7", "--connect", "tcp/router:7447", "--robot", "f4"]

  recorder:
    <<: *node
    command: ["node", "recorder", "configs/exp7.toml", "--run", "exp7", "--connect", "tcp/router:7447", "--out", "/runs/exp7.mcap"]
    volumes: ["./runs:/runs"]
