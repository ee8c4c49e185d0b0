# An evolver, a generator and two evaluators as separate containers on one ROS domain.
# Untested here (no Docker engine on the development machines).
#   docker compose -f docker/compose.yaml up --build
# The containers share a private bridge network; discovery range SUBNET lets them find each
# other on it (and nothing else: the bridge network holds only these containers).
x-pgde: &pgde
  build: {context: .., dockerfile: docker/Dockerfile}
  image: pgde
  environment:
    ROS_DOMAIN_ID: "42"
    ROS_AUTOMATIC_DISCOVERY_RANGE: SUBNET
  networks: [pgde]

services:
  generator:
    <<: *pgde
    command: ["ros2", "run", "pgde_generator", "generator"]
  evaluator_a:
    <<: *pgde
    command: ["ros2", "run", "pgde_evaluator", "evaluator", "--ros-args", "-r", "__node:=evaluator_a"]
  evaluator_b:
    <<: *pgde
    command: ["ros2", "run", "pgde_evaluator", "evaluator", "--ros-args", "-r", "__node:=evaluator_b"]
  evolver:
    <<: *pgde
    depends_on: [generator, evaluator_a, evaluator_b]
    volumes: ["./runs:/pgde/runs"]
    command: ["ros2", "run", "pgde_evolver", "evolver", "--ros-args",
              "--params-file", "/pgde/pgde_ws/install/pgde_evolver/share/pgde_evolver/params/quick.yaml",
              "-p", "output_dir:=/pgde/runs", "-p", "spawn_local:=false", "-p", "discovery_wait_s:=30.0"]

networks:
  pgde: {}
