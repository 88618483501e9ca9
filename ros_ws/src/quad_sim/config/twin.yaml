# Parameters of the twin's nodes, for `--params-file` (ros2 run / ros2 launch).
# Rendered by `python -m quad_sim.ros.graph --write` from the nodes' parameter
# tables and the twin's graph (quad_sim/ros/graph.py): edit those, not this.
# The shipped policy's flight config (config) is relative to the repository (the
# Docker image's /ws): run from there, or give its path.
recorder_node:
  ros__parameters:
    # bag folder to create (must not exist); required
    output: runs/bag
    # topics to record (the types of topics the twin does not publish come from the graph)
    topics: [path, obstacles, start_pose, odom, ground_truth, scan, cmd/rotor_forces, cmd/action, episode/status, /clock]
    # split the bag into a new file once the current one spans this many seconds of log time, as ros2 bag record's --max-bag-duration (0: never)
    max_bag_duration: 600.0
    # split the bag into a new file once the current one holds this many bytes, as ros2 bag record's --max-bag-size (0: never)
    max_bag_size: 0
    # log time from /clock (lockstep)
    use_sim_time: true
path_node:
  ros__parameters:
    # built-in scenario name or scenario YAML file
    scenario: 3d-obstacles
    # seed of the first episode
    seed: 0
sim_node:
  ros__parameters:
    # lockstep or realtime
    mode: lockstep
    # SimConfig YAML file, the same file the trainer and the evaluation take ('': the thesis's defaults; for the policy node, its policy's own flight config)
    config: policies/default/sim.yaml
    # the world's disturbances: 'ideal', 'realistic', 'harsh' or a profile YAML file (docs/model.md §13); '': the config's own (a policy's flight config: ideal)
    profile: ''
    # realtime: age (s) of the latest command after which the failsafe acts
    command_timeout: 0.1
    # wall seconds between re-sends of a state that waits for its command (lockstep: every state; realtime: an episode's first)
    resend_period: 0.5
    # lockstep: subscribers of odom (policy, recorder...) to wait for before the first state, so none misses a step
    odom_subscribers: 2
    # lockstep: subscribers of ground_truth (lidar, recorder...) to wait for before the first state
    truth_subscribers: 2
    # lockstep: seconds to poll for the next message without sleeping after each answer (0: sleep at once); faster, at the cost of a busy core while the loop runs
    busy_poll: 0.005
lidar_node:
  ros__parameters:
    # SimConfig YAML file, the same file the trainer and the evaluation take ('': the thesis's defaults; for the policy node, its policy's own flight config)
    config: policies/default/sim.yaml
    # the world's disturbances: 'ideal', 'realistic', 'harsh' or a profile YAML file (docs/model.md §13); '': the config's own (a policy's flight config: ideal)
    profile: ''
policy_node:
  ros__parameters:
    # 'baseline', a shipped policy's name ('default', the shipped one), a policy folder or a .zip
    controller: default
    # SimConfig YAML file, the same file the trainer and the evaluation take ('': the thesis's defaults; for the policy node, its policy's own flight config)
    config: policies/default/sim.yaml
    # 'action' (once per decision, on cmd/action), 'rotor_forces' (every step, on cmd/rotor_forces) or 'auto' (actions where the config parameter is set or the controller is the baseline)
    command: auto
    # lockstep: seconds to poll for the next message without sleeping after each answer (0: sleep at once); faster, at the cost of a busy core while the loop runs
    busy_poll: 0.005
    # log latency statistics every N commands
    report_every: 1000
    # a trained policy's torch threads
    torch_threads: 1
viewer_node:
  ros__parameters:
    # address the Foxglove WebSocket server binds to
    host: 127.0.0.1
    # its port (0: any free one, logged)
    port: 8765
    # frames a second of the transform, vehicle, cloud and metrics
    rate: 30.0
