# armpendant on the simulated arm by default.
#   docker build -t armpendant .
#   docker run -p 8000:8000 armpendant                       # simulated arm
#   docker run -p 8000:8000 --device /dev/ttyUSB0 armpendant \
#       armpendant serve --host 0.0.0.0 --port 8000 --serial /dev/ttyUSB0 --data /data
# Bound to 0.0.0.0 inside the container, so the server requires a token: it prints one at
# start (or pass --token). Taught positions live in the /data volume. Open it by IP address
# (http://192.168.1.20:8000/) or add --allow-host NAME to the command to use a DNS name.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    ARMPENDANT_DATA=/data

# dialout owns /dev/ttyUSB* and /dev/rfcomm* on Debian: the user needs it for --device ports
RUN useradd --create-home --uid 10001 --groups dialout pendant \
    && mkdir -p /data && chown pendant /data

WORKDIR /opt/armpendant
COPY pyproject.toml README.md ./
COPY app ./app
COPY kinematics ./kinematics
COPY static ./static
# pure Python: no compiler needed
RUN pip install . && rm -rf /var/lib/apt/lists/*

USER pendant
VOLUME ["/data"]
# 8000: pendant page, REST/WebSocket API and the 3D view (relayed on the same origin)
EXPOSE 8000

HEALTHCHECK --interval=30s --timeout=5s --start-period=20s --retries=3 \
    CMD ["python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/healthz', timeout=4)"]

CMD ["armpendant", "serve", "--host", "0.0.0.0", "--port", "8000", "--serial", "sim", "--data", "/data"]
