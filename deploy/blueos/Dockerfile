# seapick as a BlueOS extension: build on the companion computer's architecture (arm64 on a
# Raspberry Pi 4/5) from the repository root:
#   docker buildx build --platform linux/arm64 -f deploy/blueos/Dockerfile -t seapick/blueos:0.1.0 .
# BlueOS reads the LABELs below (the extension's metadata and the container's permissions).
FROM python:3.11-slim-bookworm

# OpenCV's V4L2/FFmpeg readers need these shared libraries
RUN apt-get update \
    && apt-get install -y --no-install-recommends libgl1 libglib2.0-0 \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /app
COPY pyproject.toml README.md ./
COPY shared ./shared
COPY services ./services
COPY sim ./sim
COPY missions ./missions
COPY deploy ./deploy
RUN pip install --no-cache-dir .

# one launch file beside BlueOS's zenohd and mavlink-server
CMD ["seapick", "launch", "deploy/blueos/vehicle.toml", "--no-table"]

LABEL version="0.1.0"
LABEL type="device-integration"
LABEL tags='["robotics", "manipulator", "mission"]'
LABEL requirements="core >= 1.1"
LABEL authors='[{"name": "seapick", "email": "seapick@example.invalid"}]'
LABEL company='{"about": "Soft-arm seafood collection for ArduSub ROVs", "name": "seapick", "email": "seapick@example.invalid"}'
LABEL readme="https://example.invalid/seapick/{tag}/docs/deploy.md"
LABEL links='{"documentation": "https://example.invalid/seapick/docs/deploy.md"}'
# Host network: BlueOS's zenohd (tcp/127.0.0.1:7447) and mavlink-server's UDP endpoint are on
# the host's loopback. Devices: the pneumatic driver and the cameras. Binds: the dive logs.
LABEL permissions='{\
  "NetworkMode": "host",\
  "HostConfig": {\
    "NetworkMode": "host",\
    "Binds": ["/usr/blueos/extensions/seapick:/var/lib/seapick:rw"],\
    "Privileged": false,\
    "Devices": [\
      {"PathOnHost": "/dev/ttyUSB0", "PathInContainer": "/dev/ttyUSB0", "CgroupPermissions": "rwm"},\
      {"PathOnHost": "/dev/video0", "PathInContainer": "/dev/video0", "CgroupPermissions": "rwm"},\
      {"PathOnHost": "/dev/video2", "PathInContainer": "/dev/video2", "CgroupPermissions": "rwm"}\
    ],\
    "RestartPolicy": {"Name": "unless-stopped"}\
  }\
}'
