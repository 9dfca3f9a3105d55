# Three service replicas sharing one knowledge base in an Oxigraph server, behind nginx.
#   docker compose -f docker/compose.yaml up --build      then  http://127.0.0.1:8080
services:
  store:
    image: ghcr.io/oxigraph/oxigraph:latest
    command: ["serve", "--location", "/data", "--bind", "0.0.0.0:7878"]
    volumes:
      - store-data:/data
    healthcheck:
      test: ["CMD", "/usr/local/bin/oxigraph", "--help"]
      interval: 10s

  api:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    environment:
      FITMEASURE_STORE_QUERY_URL: http://store:7878/query
      FITMEASURE_STORE_UPDATE_URL: http://store:7878/update
      FITMEASURE_SPARQL_UPDATE: key
      FITMEASURE_API_KEY: ${FITMEASURE_API_KEY:-change-me}
    depends_on:
      - store
    deploy:
      replicas: 3
    restart: unless-stopped

  lb:
    image: nginx:1.27-alpine
    volumes:
      - ./nginx.conf:/etc/nginx/nginx.conf:ro
    ports:
      - "127.0.0.1:8080:8080"
    depends_on:
      - api

volumes:
  store-data:
