# Two replicas of the service behind HAProxy, on one Docker host:
#
#   docker compose -f deploy/compose/compose.yaml up -d --build
#   curl -s --data-binary @photo.jpg -H 'Content-Type: image/jpeg' http://127.0.0.1:8000/v1/detect
#
# The balancer's settings are the ones scripts/replicas_test.sh measures (no request lost
# when a replica is killed or restarted): see deploy/compose/haproxy.cfg and docs/deploy.md.
# A rolling restart: `docker compose restart eye-1`, wait for it to be healthy, then eye-2.
name: digital-eye

x-eye: &eye
  build:
    context: ../..
  image: digital-eye:0.1.0
  read_only: true
  tmpfs: [/tmp]
  # one worker, two search threads per replica; SIGTERM: readiness off, 2 s drain, then
  # up to 20 s for the requests in flight (stop_grace_period leaves room for both)
  command: ["digital-eye", "serve", "--workers", "1", "--drain-delay", "2", "--graceful-timeout", "20"]
  environment:
    DIGITAL_EYE_THREADS: "2"
    OMP_NUM_THREADS: "1"
  stop_grace_period: 30s
  restart: unless-stopped
  deploy:
    resources:
      limits:
        memory: 1g

services:
  eye-1: *eye
  eye-2: *eye
  lb:
    image: haproxy:2.6
    volumes:
      - ./haproxy.cfg:/usr/local/etc/haproxy/haproxy.cfg:ro
    ports:
      - "127.0.0.1:8000:8000"
    depends_on: [eye-1, eye-2]
    restart: unless-stopped
