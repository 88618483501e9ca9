# The twin, training and evaluation on ROS 2 Jazzy (Ubuntu 24.04), built with colcon.
# Build from the repository root:  docker build -f docker/Dockerfile -t quad-twin .
# Run the demo (the twin with the shipped policy, recorded, then its report):
#   docker run --rm quad-twin
# One container per node: docker compose -f docker/compose.yaml up
FROM ros:jazzy

ENV DEBIAN_FRONTEND=noninteractive PIP_BREAK_SYSTEM_PACKAGES=1
RUN apt-get update && apt-get install -y --no-install-recommends \
        python3-pip python3-numpy python3-yaml python3-matplotlib \
    && rm -rf /var/lib/apt/lists/*
# torch first and pinned. The default index serves a CUDA build of several GB: pass a CPU-only
# index for torch with --build-arg TORCH_INDEX_URL=... to keep the image small.
ARG TORCH_INDEX_URL=""
RUN pip3 install --no-cache-dir torch==2.13.0 ${TORCH_INDEX_URL:+--index-url $TORCH_INDEX_URL} \
    && pip3 install --no-cache-dir numba==0.68.1 gymnasium==1.4.0 stable-baselines3==2.9.2 \
        mcap==1.6.0 rosbags==0.11.9 tqdm==4.70.1 rich==15.0.0 tensorboard==2.22.0 pytest==9.2.0 \
        hypothesis==6.175.0 ruff==0.17.7 foxglove-sdk==0.30.3 websockets==17.4 jsonschema==4.26.0 "ray[tune]==2.61.0"

WORKDIR /ws
COPY ros_ws/src src
COPY policies /ws/policies
RUN . /opt/ros/jazzy/setup.sh && colcon build --packages-select quad_sim quad_policy quad_train

ENV ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
COPY docker/entrypoint.sh /entrypoint.sh
ENTRYPOINT ["/entrypoint.sh"]
# As make demo: the shipped policy (found in /ws/policies), which flies its own flight config.
CMD ["bash", "-c", "ros2 run quad_sim twin --scenario 3d-obstacles --seed 0 --controller default --record /ws/runs/demo/bag && ros2 run quad_sim report /ws/runs/demo/bag --out /ws/runs/demo"]
