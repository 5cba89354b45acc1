# exp7 as containers, secure: docker-compose.yml with the run's identities, mTLS
# and the router's ACL (docs/security.md), the certificates as mounted secrets.
#   swarm secrets secrets/ configs/exp7.toml --run exp7 --host router --mount /run/secrets
#   docker compose -f docker-compose.secure.yml up --build
# Every service sees only its own key, certificate and zenoh config, and the CA.
x-node: &node
  build: .
  image: swarm:latest
  depends_on: [router]
  restart: "no"

services:
  router:
    image: eclipse/zenoh:1.10.2
    command:
    - -c
    - /run/secrets/router.json5
    secrets:
    - ca.pem
    - router.key
    - router.pem
    - router.json5
  world:
    <<: *node
    command:
    - node
    - world
    - configs/exp7.toml
    - --run
    - exp7
    - --zenoh-config
    - /run/secrets/world.json5
    - --expect
    - leader/leader
    - --expect
    - follower/f1
    - --expect
    - follower/f2
    - --expect
    - follower/f3
    - --expect
    - follower/f4
    - --expect
    - recorder/recorder
    secrets:
    - ca.pem
    - world.key
    - world.pem
    - world.json5
  planner:
    <<: *node
    command:
    - node
    - planner
    - configs/exp7.toml
    - --run
    - exp7
    - --zenoh-config
    - /run/secrets/planner.json5
    secrets:
    - ca.pem
    - planner.key
    - planner.pem
    - planner.json5
  leader:
    <<: *node
    command:
    - node
    - leader
    - configs/exp7.toml
    - --run
    - exp7
    - --zenoh-config
    - /run/secrets/leader.json5
    - --robot
    - leader
    secrets:
    - ca.pem
    - leader.key
    - leader.pem
    - leader.json5
  f1:
    <<: *node
    command:
    - node
    - follower
    - configs/exp7.toml
    - --run
    - exp7
    - --zenoh-config
    - /run/secrets/f1.json5
    - --robot
    - f1
    secrets:
    - ca.pem
    - f1.key
    - f1.pem
    - f1.json5
  f2:
    <<: *node
    command:
    - node
    - follower
    - configs/exp7.toml
    - --run
    - exp7
    - --zenoh-config
    - /run/secrets/f2.json5
    - --robot
    - f2
    secrets:
    - ca.pem
    - f2.key
    - f2.pem
    - f2.json5
  f3:
    <<: *node
    command:
    - node
    - follower
    - configs/exp7.toml
    - --run
    - exp7
    - --zenoh-config
    - /run/secrets/f3.json5
    - --robot
    - f3
    secrets:
    - ca.pem
    - f3.key
    - f3.pem
    - f3.json5
  f4:
    <<: *node
    command:
    - node
    - follower
    - configs/exp7.toml
    - --run
    - exp7
    - --zenoh-config
    - /run/secrets/f4.json5
    - --robot
    - f4
    secrets:
    - ca.pem
    - f4.key
    - f4.pem
    - f4.json5
  recorder:
    <<: *node
    command:
    - node
    - recorder
    - configs/exp7.toml
    - --run
    - exp7
    - --zenoh-config
    - /run/secrets/recorder.json5
    - --out
    - /runs/exp7.mcap
    secrets:
    - ca.pem
    - recorder.key
    - recorder.pem
    - recorder.json5
    volumes:
    - ./runs:/runs
secrets:
  ca.pem:
    file: ./secrets/ca.pem
  router.key:
    file: ./secrets/router.key
  router.pem:
    file: ./secrets/router.pem
  router.json5:
    file: ./secrets/router.json5
  world.key:
    file: ./secrets/world.key
  world.pem:
    file: ./secrets/world.pem
  world.json5:
    file: ./secrets/world.json5
  planner.key:
    file: ./secrets/planner.key
  planner.pem:
    file: ./secrets/planner.pem
  planner.json5:
    file: ./secrets/planner.json5
  leader.key:
    file: ./secrets/leader.key
  leader.pem:
    file: ./secrets/leader.pem
  leader.json5:
    file: ./secrets/leader.json5
  f1.key:
    file: ./secrets/f1.key
  f1.pem:
    file: ./secrets/f1.pem
  f1.json5:
    file: ./secrets/f1.json5
  f2.key:
    file: ./secrets/f2.key
  f2.pem:
    file: ./secrets/f2.pem
  f2.json5:
    file: ./secrets/f2.json5
  f3.key:
    file: ./secrets/f3.key
  f3.pem:
    file: ./secrets/f3.pem
  f3.json5:
    file: ./secrets/f3.json5
  f4.key:
    file: ./secrets/f4.key
  f4.pem:
    file: ./secrets/f4.pem
  f4.json5:
    file: ./secrets/f4.json5
  recorder.key:
    file: ./secrets/recorder.key
  recorder.pem:
    file: ./secrets/recorder.pem
  recorder.json5:
    file: ./secrets/recorder.json5
