# commserver: the robot radio emulator as a service.
#   docker build -t commserver .
#   docker run -p 7100-7102:7100-7102 -e COMMSERVER_CONTROL_TOKEN=... commserver
FROM python:3.12-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

RUN useradd --create-home --uid 10001 commserver
WORKDIR /app
COPY pyproject.toml README.md ./
COPY src ./src
RUN pip install . && rm -rf /app/src

USER commserver
EXPOSE 7100 7101 7102
# Every setting can also come from COMMSERVER_<NAME> variables (see the README).
ENV COMMSERVER_LOG_FORMAT=json
ENTRYPOINT ["commserver", "serve", "--host", "0.0.0.0"]
