# driftfleet: one image for the API and the workers.
#   docker build -t driftfleet .
#   docker run -p 8000:8000 driftfleet                      # API, embedded executor (no Redis)
#   docker run -e REDIS_URL=redis://redis:6379/0 driftfleet api
#   docker run -e REDIS_URL=redis://redis:6379/0 driftfleet worker
# "api" is `driftfleet serve`: deadlines for slow clients and the connection cap come from
# DRIFTFLEET_HEADERS_TIMEOUT_S, _BODY_TIMEOUT_S, _KEEP_ALIVE_S, _MAX_CONNECTIONS (docs/operating.md).

FROM python:3.11-slim AS build
WORKDIR /src
RUN python -m venv /opt/venv
ENV PATH=/opt/venv/bin:$PATH PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1
COPY pyproject.toml README.md LICENSE ./
# schemas/, workers/ and service/ install as driftfleet.schemas, ... (package-dir); the SDK in
# clients/ is its own distribution, a dependency of the server: both from this checkout.
COPY driftfleet driftfleet
COPY schemas schemas
COPY workers workers
COPY service service
COPY clients clients
RUN pip install ./clients .

FROM python:3.11-slim AS runtime
RUN useradd --system --uid 10001 --home-dir /app --create-home driftfleet
COPY --from=build /opt/venv /opt/venv
COPY examples /app/examples
ENV PATH=/opt/venv/bin:$PATH PYTHONUNBUFFERED=1 MPLBACKEND=Agg
WORKDIR /app
USER driftfleet
EXPOSE 8000
COPY scripts/docker-entrypoint.sh /usr/local/bin/entrypoint
HEALTHCHECK --interval=30s --timeout=3s CMD python -c "import urllib.request,sys; urllib.request.urlopen('http://127.0.0.1:' + __import__('os').environ.get('PORT','8000') + '/v1/health', timeout=2)" || exit 1
ENTRYPOINT ["/usr/local/bin/entrypoint"]
CMD ["api"]
