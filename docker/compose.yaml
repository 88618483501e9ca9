# One container per node of the twin, talking DDS across containers on a private
# bridge network. Rendered by `python -m quad_sim.ros.graph --write` from the twin's
# graph (quad_sim/ros/graph.py): edit that, not this.
# Build the image first:  docker build -f docker/Dockerfile -t quad-twin .
# Then:                   docker compose -f docker/compose.yaml up
# Bags land in ./runs/compose (the recorder's volume).
x-node: &node
  image: quad-twin
  environment:
    ROS_DOMAIN_ID: "7"
    # Across containers discovery must leave the host's loopback: SUBNET keeps it on
    # the compose network.
    ROS_AUTOMATIC_DISCOVERY_RANGE: SUBNET
  networks: [twin]

services:
  recorder:
    <<: *node
    command: ros2 run quad_sim recorder_node --ros-args -p output:=/runs/compose/bag -p max_bag_duration:=600.0 -p use_sim_time:=true
    volumes: ["../runs:/runs"]
  path:
    <<: *node
    command: ros2 run quad_sim path_node --ros-args -p scenario:=3d-obstacles -p seed:=0
  sim:
    <<: *node
    command: ros2 run quad_sim sim_node --ros-args -p mode:=lockstep -p odom_subscribers:=2 -p truth_subscribers:=2 -p busy_poll:=0.005 -p config:=policies/default/sim.yaml
  lidar:
    <<: *node
    command: ros2 run quad_sim lidar_node --ros-args -p config:=policies/default/sim.yaml
  policy:
    <<: *node
    command: ros2 run quad_sim policy_node --ros-args -p controller:=default -p command:=auto -p busy_poll:=0.005 -p config:=policies/default/sim.yaml

networks:
  twin: {}
