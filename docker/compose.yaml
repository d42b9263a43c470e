# Several gsh-server replicas behind nginx (gRPC over HTTP/2): clients see one address,
# localhost:50051 (GSH_PORT overrides). From the repository root:
#   docker compose -f docker/compose.yaml up --build -d
#   build/release/client/gsh-client --address localhost:50051 classify scan.pcd
# More replicas: docker compose -f docker/compose.yaml up -d --scale gsh=5 && docker compose -f docker/compose.yaml restart lb
# Another model: add -f docker/compose.model.yaml with GSH_MODEL_FILE=/abs/path/bundle.gshm.
name: gsh

services:
  gsh:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: gsh:latest
    deploy:
      replicas: 3
      resources:
        limits:
          cpus: "2"
          memory: 1g
    environment:
      # One pipeline worker per CPU of the limit above (0 would take the host's cores).
      GSH_WORKERS: "2"
    # Every replica is checked the way the image's HEALTHCHECK does; nginx starts once all pass.
    healthcheck:
      test: ["CMD", "gsh-client", "--address", "localhost:50051", "--timeout", "3", "health"]
      interval: 10s
      timeout: 5s
      retries: 3
      start_period: 30s
    # SIGTERM, then GSH_DRAIN_SECONDS (10) for in-flight calls and ~2 s for the metrics endpoint.
    stop_grace_period: 20s
    restart: unless-stopped
    read_only: true
    tmpfs: [/tmp]
    cap_drop: [ALL]
    security_opt: ["no-new-privileges:true"]
    # gRPC 50051 and metrics 9464 stay on the compose network (a scraper there finds the
    # replicas as the DNS name 'gsh'); only the balancer is published.

  lb:
    image: docker.io/library/nginx:1.28
    depends_on:
      gsh:
        condition: service_healthy
    ports:
      - "${GSH_PORT:-50051}:50051"
    volumes:
      - ./nginx/nginx.conf:/etc/nginx/nginx.conf:ro
    restart: unless-stopped
