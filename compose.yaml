# docker compose up --scale worker=2
services:
  redis:
    image: redis:7
    # The queue's Redis: durable and never evicting; reachable only on the compose network.
    command: ["redis-server", "--appendonly", "yes", "--appendfsync", "always",
              "--maxmemory", "2gb", "--maxmemory-policy", "noeviction"]
    volumes: ["redis-data:/data"]
  cache:
    image: redis:7
    # The field cache: evicts the least recently used fields, keeps nothing on disk.
    command: ["redis-server", "--maxmemory", "2gb", "--maxmemory-policy", "allkeys-lru",
              "--save", "", "--appendonly", "no"]
  api:
    build: .
    command: ["api"]
    environment:
      REDIS_URL: redis://redis:6379/0
      DRIFTFLEET_CACHE_REDIS_URL: redis://cache:6379/0
      DRIFTFLEET_API_KEYS: ${DRIFTFLEET_API_KEYS:-}
    ports: ["8000:8000"]
    depends_on: [redis, cache]
  worker:
    build: .
    command: ["worker"]
    healthcheck:
      disable: true  # the image's check probes the API; workers have no port
    environment:
      REDIS_URL: redis://redis:6379/0
      DRIFTFLEET_CACHE_REDIS_URL: redis://cache:6379/0
    depends_on: [redis, cache]
volumes:
  redis-data:
