# PGDE on the official ROS 2 Jazzy image (real ROS: apt's rclpy and ros2cli; no wheels, no shim).
# Untested here (no Docker engine on the development machines); kept minimal and standard.
#   docker build -f docker/Dockerfile -t pgde .
#   docker run --rm pgde                      # the main job (quick.yaml)
FROM ros:jazzy-ros-base

RUN apt-get update && apt-get install -y --no-install-recommends \
        python3-pip ros-jazzy-rosidl-default-generators \
    && rm -rf /var/lib/apt/lists/*

# The method's Python dependencies, same pins as requirements.txt (ROS itself comes from apt).
# torch==2.13.0 from PyPI is a CUDA build; point pip at a CPU wheel index to get a small image.
COPY docker/requirements.txt /tmp/requirements.txt
RUN pip3 install --no-cache-dir --break-system-packages -r /tmp/requirements.txt

WORKDIR /pgde
COPY pgde_ws/src pgde_ws/src
RUN . /opt/ros/jazzy/setup.sh && cd pgde_ws && colcon build --cmake-args -DBUILD_TESTING=OFF

COPY docker/entrypoint.sh /entrypoint.sh
ENTRYPOINT ["/entrypoint.sh"]
CMD ["ros2", "run", "pgde_evolver", "evolver", "--ros-args", "--params-file", "/pgde/pgde_ws/install/pgde_evolver/share/pgde_evolver/params/quick.yaml", "-p", "output_dir:=/pgde/runs"]
