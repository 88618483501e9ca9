# The simulation core, training and evaluation on ROS 2 Jazzy (Ubuntu 24.04).
# Build from the repository root:  docker build -f docker/Dockerfile -t quad-twin .
# Run the demo:                    docker run --rm quad-twin
FROM ros:jazzy

ENV DEBIAN_FRONTEND=noninteractive PIP_BREAK_SYSTEM_PACKAGES=1
RUN apt-get update && apt-get install -y --no-install-recommends \
        python3-pip python3-numpy python3-yaml python3-matplotlib \
    && rm -rf /var/lib/apt/lists/*
# torch first and pinned. The default index serves a CUDA build of several GB: pass a CPU-only
# index for torch with --build-arg TORCH_INDEX_URL=... to keep the image small.
ARG TORCH_INDEX_URL=""
RUN pip3 install --no-cache-dir torch==2.13.0 ${TORCH_INDEX_URL:+--index-url $TORCH_INDEX_URL} \
    && pip3 install --no-cache-dir gymnasium==1.4.0 stable-baselines3==2.9.2 mcap==1.6.0 \
        rosbags==0.11.9 tqdm==4.70.1 rich==15.0.0 tensorboard==2.22.0 pytest==9.2.0

WORKDIR /ws
COPY ros_ws/src src
COPY policies /ws/policies
RUN . /opt/ros/jazzy/setup.sh && colcon build --packages-select quad_sim quad_train

ENV ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
CMD ["bash", "-c", ". /ws/install/setup.bash && quad_train evaluate --controller baseline --scenario 3d 3d-obstacles --episodes 50 --out /ws/runs/demo"]
