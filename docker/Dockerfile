# Fit to Measure service image: build wheels in one stage, run as a non-root user in the next.
FROM python:3.11-slim AS build
WORKDIR /src
COPY pyproject.toml README.md ./
COPY app app
COPY reasoner reasoner
COPY perception perception
COPY ontology ontology
RUN pip wheel --no-cache-dir --wheel-dir /wheels .

FROM python:3.11-slim
# Open3D needs libusb and libgomp; PUT /ontology validation needs the OWL API and a JDK.
RUN apt-get update \
 && apt-get install -y --no-install-recommends libusb-1.0-0 libgomp1 libowlapi-java default-jdk-headless \
 && rm -rf /var/lib/apt/lists/*
COPY --from=build /wheels /wheels
RUN pip install --no-cache-dir /wheels/*.whl && rm -rf /wheels
RUN useradd --create-home --uid 10001 fitmeasure
USER fitmeasure
ENV FITMEASURE_WATCH_ONTOLOGY=false \
    OMP_NUM_THREADS=1 \
    OPENBLAS_NUM_THREADS=1 \
    NUMBA_CACHE_DIR=/home/fitmeasure/.cache/numba
# compile the size kernels into the image, so that no replica compiles them at start
RUN python -c "from perception.size import warm_up; warm_up()"
EXPOSE 8000
HEALTHCHECK --interval=10s --timeout=3s --start-period=20s --retries=3 \
  CMD python -c "import urllib.request,sys; sys.exit(urllib.request.urlopen('http://127.0.0.1:8000/healthz', timeout=2).status != 200)"
CMD ["fitmeasure", "serve", "--host", "0.0.0.0", "--port", "8000"]
