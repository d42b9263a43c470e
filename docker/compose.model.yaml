# Serves another model bundle from the host instead of the one baked into the image:
#   GSH_MODEL_FILE=$PWD/my.gshm docker compose -f docker/compose.yaml -f docker/compose.model.yaml up -d
services:
  gsh:
    environment:
      GSH_MODEL: /models/mounted.gshm
    volumes:
      - type: bind
        source: ${GSH_MODEL_FILE:?set GSH_MODEL_FILE to the absolute path of a .gshm bundle}
        target: /models/mounted.gshm
        read_only: true
