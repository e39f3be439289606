# Bionic Dog on ROS 2 Jazzy: the three node packages built with colcon; the default command runs the demo.
# Build from the repository root:  docker build -f docker/Dockerfile -t bionic-dog .
# Run the demo (Ctrl-C stops it):   docker run --rm -it bionic-dog
FROM ros:jazzy

SHELL ["/bin/bash", "-o", "pipefail", "-c"]

# ROS packages come from the image's apt sources, which move with the Jazzy sync; they are not version-pinned.
# hadolint ignore=DL3008
RUN apt-get update \
    && apt-get install -y --no-install-recommends \
        python3-venv \
        python3-numpy \
        ros-jazzy-rmw-fastrtps-cpp \
        ros-jazzy-sensor-msgs \
        ros-jazzy-nav-msgs \
        ros-jazzy-std-srvs \
        ros-jazzy-rosgraph-msgs \
        ros-jazzy-ros2topic \
    && rm -rf /var/lib/apt/lists/*

# Python packages ROS does not ship, in a venv that still sees the apt-installed rclpy and messages.
# torch (CPU) is needed only for dqn_decision mode:=train.
RUN python3 -m venv --system-site-packages /opt/dog-venv \
    && /opt/dog-venv/bin/pip install --no-cache-dir \
        mujoco==4.0.1 gymnasium==1.4.0 safetensors==0.8.0 \
    && /opt/dog-venv/bin/pip install --no-cache-dir --index-url https://download.pytorch.org/whl/cpu torch==2.13.0

WORKDIR /ws
COPY dog_common src/dog_common
COPY sim_bridge src/sim_bridge
COPY joint_executor src/joint_executor
COPY dog_tools src/dog_tools
COPY dqn_decision src/dqn_decision
COPY dog_learning src/dog_learning
COPY ros_ws/run_dog.sh ros_ws/run_dog.sh
COPY ros_ws/config ros_ws/config

RUN source /opt/ros/jazzy/setup.bash \
    && source /opt/dog-venv/bin/activate \
    && colcon build --symlink-install --base-paths src

ENV DOG_PYTHON=/opt/dog-venv/bin/python \
    RMW_IMPLEMENTATION=rmw_fastrtps_cpp \
    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST \
    PYTHONUNBUFFERED=1

CMD ["bash", "-c", "source /opt/ros/jazzy/setup.bash && source /ws/install/setup.bash && exec /ws/ros_ws/run_dog.sh"]
