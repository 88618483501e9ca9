# Parameters of the twin's nodes, for `--params-file` (ros2 run / ros2 launch).
path_node:
  ros__parameters:
    scenario: 3d-obstacles     # built-in name or a scenario YAML file
    seed: 0
sim_node:
  ros__parameters:
    mode: lockstep             # or realtime
    config: ''                 # SimConfig YAML ('' = the thesis values)
    command_timeout: 0.1       # realtime: failsafe after this many seconds without a command
    resend_period: 0.5         # lockstep: re-send the waiting state this often (wall s)
    odom_subscribers: 2        # lockstep: lidar + policy (+1 per recorder or monitor)
    busy_poll: 0.005           # lockstep: poll this long for the next message (0: sleep)
# The LIDAR and policy nodes stamp what they publish with the stamp of what they answer and
# read no clock: on sim time, each /clock message would cost them a callback per step.
lidar_node:
  ros__parameters:
    config: ''
policy_node:
  ros__parameters:
    controller: baseline       # or default (the shipped policy) or a policy .zip
    command: auto              # action (once per decision) or rotor_forces (every step)
    config: ''
    report_every: 1000
    torch_threads: 1           # a trained policy's; more only stall on a busy machine
    busy_poll: 0.005           # lockstep: poll this long for the next state (0: sleep)
recorder_node:
  ros__parameters:
    output: runs/bag
    use_sim_time: true
