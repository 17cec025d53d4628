# The operating room's four hosts (docs/security.md, "Containers"), from the one image of
# docker/Dockerfile: on each machine run only its host's profile,
#   OCTCAL_CREDENTIALS=/path/to/credentials docker compose -f docker/compose.yaml --profile oct-host up
# with the credentials made once, offline, by
#   deploy/security/make-credentials.sh init /path/to/credentials --deployment multi-host
# and copied to each host (its identities and the three shared files; never private/).
# Each service gets only its own identity, as secrets under /run/secrets/octcal. Every
# container uses its host's network (the fixed addresses of deploy/or/fastdds_profiles.xml:
# robot-host 10.73.0.11, oct-host 10.73.0.12, segmentation-host 10.73.0.13, navigation-host
# 10.73.0.14); only the acquisition and the distortion service, which hand volumes to each other
# through shared memory, use the host's IPC namespace (ipc: host, the host's /dev/shm).
# tests/or_topology.sh runs the same hosts, services and identities in network namespaces, and
# compose_test checks that the two agree. Written for Docker Compose v2; no Docker engine runs
# on the project's machines, so this file is checked, not run, by the tests.
x-octcal: &octcal
  image: octcal
  build:
    context: ..
    dockerfile: docker/Dockerfile
  network_mode: host
  stop_signal: SIGINT
  restart: unless-stopped
  environment:
    OCTCAL_DOMAIN: "0"
    OCTCAL_SECURITY_DIR: /run/secrets/octcal
    FASTRTPS_DEFAULT_PROFILES_FILE: /usr/share/octcal/deploy/or/fastdds_profiles.xml

services:
  # robot-host
  robot:
    <<: *octcal
    profiles: [robot-host]
    command: ["robot", "--size", "small", "--slides", "3"]
    secrets:
      - {source: identity_ca, target: /run/secrets/octcal/identity_ca.pem}
      - {source: permissions_ca, target: /run/secrets/octcal/permissions_ca.pem}
      - {source: governance, target: /run/secrets/octcal/governance.smime}
      - {source: robot_cert, target: /run/secrets/octcal/robot/cert.pem}
      - {source: robot_key, target: /run/secrets/octcal/robot/key.pem}
      - {source: robot_permissions, target: /run/secrets/octcal/robot/permissions.smime}
  # oct-host
  acquisition:
    <<: *octcal
    profiles: [oct-host]
    ipc: host
    command: ["acquisition", "--size", "small", "--render-threads", "2"]
    secrets:
      - {source: identity_ca, target: /run/secrets/octcal/identity_ca.pem}
      - {source: permissions_ca, target: /run/secrets/octcal/permissions_ca.pem}
      - {source: governance, target: /run/secrets/octcal/governance.smime}
      - {source: acquisition_cert, target: /run/secrets/octcal/acquisition/cert.pem}
      - {source: acquisition_key, target: /run/secrets/octcal/acquisition/key.pem}
      - {source: acquisition_permissions, target: /run/secrets/octcal/acquisition/permissions.smime}
  distortion:
    <<: *octcal
    profiles: [oct-host]
    ipc: host
    command: ["distortion", "--calibrate-slides", "3"]
    secrets:
      - {source: identity_ca, target: /run/secrets/octcal/identity_ca.pem}
      - {source: permissions_ca, target: /run/secrets/octcal/permissions_ca.pem}
      - {source: governance, target: /run/secrets/octcal/governance.smime}
      - {source: distortion_cert, target: /run/secrets/octcal/distortion/cert.pem}
      - {source: distortion_key, target: /run/secrets/octcal/distortion/key.pem}
      - {source: distortion_permissions, target: /run/secrets/octcal/distortion/permissions.smime}
  # segmentation-host
  tip-detection:
    <<: *octcal
    profiles: [segmentation-host]
    command: ["tip-detection", "--model-wait", "3600"]
    secrets:
      - {source: identity_ca, target: /run/secrets/octcal/identity_ca.pem}
      - {source: permissions_ca, target: /run/secrets/octcal/permissions_ca.pem}
      - {source: governance, target: /run/secrets/octcal/governance.smime}
      - {source: tip-detection_cert, target: /run/secrets/octcal/tip-detection/cert.pem}
      - {source: tip-detection_key, target: /run/secrets/octcal/tip-detection/key.pem}
      - {source: tip-detection_permissions, target: /run/secrets/octcal/tip-detection/permissions.smime}
  estimation:
    <<: *octcal
    profiles: [segmentation-host]
    command: ["estimation"]
    secrets:
      - {source: identity_ca, target: /run/secrets/octcal/identity_ca.pem}
      - {source: permissions_ca, target: /run/secrets/octcal/permissions_ca.pem}
      - {source: governance, target: /run/secrets/octcal/governance.smime}
      - {source: estimation_cert, target: /run/secrets/octcal/estimation/cert.pem}
      - {source: estimation_key, target: /run/secrets/octcal/estimation/key.pem}
      - {source: estimation_permissions, target: /run/secrets/octcal/estimation/permissions.smime}
  # navigation-host
  bridge:
    <<: *octcal
    profiles: [navigation-host]
    command: ["bridge", "--bind", "10.73.0.14"]
    secrets:
      - {source: identity_ca, target: /run/secrets/octcal/identity_ca.pem}
      - {source: permissions_ca, target: /run/secrets/octcal/permissions_ca.pem}
      - {source: governance, target: /run/secrets/octcal/governance.smime}
      - {source: bridge_cert, target: /run/secrets/octcal/bridge/cert.pem}
      - {source: bridge_key, target: /run/secrets/octcal/bridge/key.pem}
      - {source: bridge_permissions, target: /run/secrets/octcal/bridge/permissions.smime}
  subscriber:
    <<: *octcal
    profiles: [navigation-host]
    command: ["octcal", "echo", "octcal/calibration/result", "--security-role", "navigation"]
    secrets:
      - {source: identity_ca, target: /run/secrets/octcal/identity_ca.pem}
      - {source: permissions_ca, target: /run/secrets/octcal/permissions_ca.pem}
      - {source: governance, target: /run/secrets/octcal/governance.smime}
      - {source: navigation_cert, target: /run/secrets/octcal/navigation/cert.pem}
      - {source: navigation_key, target: /run/secrets/octcal/navigation/key.pem}
      - {source: navigation_permissions, target: /run/secrets/octcal/navigation/permissions.smime}
  operator:
    <<: *octcal
    profiles: [navigation-host]
    restart: "no"  # one calibration run; `docker compose run operator` for another
    command: ["octcal", "calibrate", "--live", "--trajectory", "1"]
    secrets:
      - {source: identity_ca, target: /run/secrets/octcal/identity_ca.pem}
      - {source: permissions_ca, target: /run/secrets/octcal/permissions_ca.pem}
      - {source: governance, target: /run/secrets/octcal/governance.smime}
      - {source: operator_cert, target: /run/secrets/octcal/operator/cert.pem}
      - {source: operator_key, target: /run/secrets/octcal/operator/key.pem}
      - {source: operator_permissions, target: /run/secrets/octcal/operator/permissions.smime}

secrets:
  identity_ca:
    file: ${OCTCAL_CREDENTIALS:?make the credentials with deploy/security/make-credentials.sh and set OCTCAL_CREDENTIALS}/identity_ca.pem
  permissions_ca:
    file: ${OCTCAL_CREDENTIALS:?make the credentials with deploy/security/make-credentials.sh and set OCTCAL_CREDENTIALS}/permissions_ca.pem
  governance:
    file: ${OCTCAL_CREDENTIALS:?make the credentials with deploy/security/make-credentials.sh and set OCTCAL_CREDENTIALS}/governance.smime
  robot_cert:
    file: ${OCTCAL_CREDENTIALS:?make the credentials with deploy/security/make-credentials.sh and set OCTCAL_CREDENTIALS}/robot/cert.pem
  robot_key:
    file: ${OCTCAL_CREDENTIALS:?make the credentials with deploy/security/make-credentials.sh and set OCTCAL_CREDENTIALS}/robot/key.pem
  robot_permissions:
    file: ${OCTCAL_CREDENTIALS:?make the credentials with deploy/security/make-credentials.sh and set OCTCAL_CREDENTIALS}/robot/permissions.smime
  acquisition_cert:
    file: ${OCTCAL_CREDENTIALS:?make the credentials with deploy/security/make-credentials.sh and set OCTCAL_CREDENTIALS}/acquisition/cert.pem
  acquisition_key:
    file: ${OCTCAL_CREDENTIALS:?make the credentials with deploy/security/make-credentials.sh and set OCTCAL_CREDENTIALS}/acquisition/key.pem
  acquisition_permissions:
    file: ${OCTCAL_CREDENTIALS:?make the credentials with deploy/security/make-credentials.sh and set OCTCAL_CREDENTIALS}/acquisition/permissions.smime
  distortion_cert:
    file: ${OCTCAL_CREDENTIALS:?make the credentials with deploy/security/make-credentials.sh and set OCTCAL_CREDENTIALS}/distortion/cert.pem
  distortion_key:
    file: ${OCTCAL_CREDENTIALS:?make the credentials with deploy/security/make-credentials.sh and set OCTCAL_CREDENTIALS}/distortion/key.pem
  distortion_permissions:
    file: ${OCTCAL_CREDENTIALS:?make the credentials with deploy/security/make-credentials.sh and set OCTCAL_CREDENTIALS}/distortion/permissions.smime
  tip-detection_cert:
    file: ${OCTCAL_CREDENTIALS:?make the credentials with deploy/security/make-credentials.sh and set OCTCAL_CREDENTIALS}/tip-detection/cert.pem
  tip-detection_key:
    file: ${OCTCAL_CREDENTIALS:?make the credentials with deploy/security/make-credentials.sh and set OCTCAL_CREDENTIALS}/tip-detection/key.pem
  tip-detection_permissions:
    file: ${OCTCAL_CREDENTIALS:?make the credentials with deploy/security/make-credentials.sh and set OCTCAL_CREDENTIALS}/tip-detection/permissions.smime
  estimation_cert:
    file: ${OCTCAL_CREDENTIALS:?make the credentials with deploy/security/make-credentials.sh and set OCTCAL_CREDENTIALS}/estimation/cert.pem
  estimation_key:
    file: ${OCTCAL_CREDENTIALS:?make the credentials with deploy/security/make-credentials.sh and set OCTCAL_CREDENTIALS}/estimation/key.pem
  estimation_permissions:
    file: ${OCTCAL_CREDENTIALS:?make the credentials with deploy/security/make-credentials.sh and set OCTCAL_CREDENTIALS}/estimation/permissions.smime
  bridge_cert:
    file: ${OCTCAL_CREDENTIALS:?make the credentials with deploy/security/make-credentials.sh and set OCTCAL_CREDENTIALS}/bridge/cert.pem
  bridge_key:
    file: ${OCTCAL_CREDENTIALS:?make the credentials with deploy/security/make-credentials.sh and set OCTCAL_CREDENTIALS}/bridge/key.pem
  bridge_permissions:
    file: ${OCTCAL_CREDENTIALS:?make the credentials with deploy/security/make-credentials.sh and set OCTCAL_CREDENTIALS}/bridge/permissions.smime
  navigation_cert:
    file: ${OCTCAL_CREDENTIALS:?make the credentials with deploy/security/make-credentials.sh and set OCTCAL_CREDENTIALS}/navigation/cert.pem
  navigation_key:
    file: ${OCTCAL_CREDENTIALS:?make the credentials with deploy/security/make-credentials.sh and set OCTCAL_CREDENTIALS}/navigation/key.pem
  navigation_permissions:
    file: ${OCTCAL_CREDENTIALS:?make the credentials with deploy/security/make-credentials.sh and set OCTCAL_CREDENTIALS}/navigation/permissions.smime
  operator_cert:
    file: ${OCTCAL_CREDENTIALS:?make the credentials with deploy/security/make-credentials.sh and set OCTCAL_CREDENTIALS}/operator/cert.pem
  operator_key:
    file: ${OCTCAL_CREDENTIALS:?make the credentials with deploy/security/make-credentials.sh and set OCTCAL_CREDENTIALS}/operator/key.pem
  operator_permissions:
    file: ${OCTCAL_CREDENTIALS:?make the credentials with deploy/security/make-credentials.sh and set OCTCAL_CREDENTIALS}/operator/permissions.smime
