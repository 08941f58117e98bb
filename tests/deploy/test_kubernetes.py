"""deploy/kubernetes/worlds.yaml, parsed and checked against the server and the Dockerfile.

No cluster runs here, so the manifest is checked for the structure that matters: an
indexed Job whose completion index becomes each world's seed, ports equal to the server's
defaults on both the pods and the headless Service, the Dockerfile's non-root user, probes
on real ports.
"""

from __future__ import annotations

import json
import math
import re
import tomllib
from pathlib import Path
from typing import Any

import pytest
import yaml

from commserver.cli import _parser
from commserver.config import FIELDS, ServerConfig, env_name, resolve
from commserver.protocol.ops import OPS
from commserver.server.fleet import STOP_WAIT

ROOT = Path(__file__).resolve().parents[2]
MANIFEST = ROOT / "deploy" / "kubernetes" / "worlds.yaml"
INDEX_FIELD = "metadata.annotations['batch.kubernetes.io/job-completion-index']"


def documents() -> dict[str, dict[str, Any]]:
    docs = [d for d in yaml.safe_load_all(MANIFEST.read_text()) if d is not None]
    by_kind = {d["kind"]: d for d in docs}
    assert sorted(by_kind) == ["Job", "Service"]
    return by_kind


@pytest.fixture
def job() -> dict[str, Any]:
    return documents()["Job"]


@pytest.fixture
def service() -> dict[str, Any]:
    return documents()["Service"]


def container(job: dict[str, Any]) -> dict[str, Any]:
    containers = job["spec"]["template"]["spec"]["containers"]
    assert len(containers) == 1
    result: dict[str, Any] = containers[0]
    return result


def test_an_indexed_job_runs_every_world_at_once(job: dict[str, Any]) -> None:
    spec = job["spec"]
    assert (job["apiVersion"], spec["completionMode"]) == ("batch/v1", "Indexed")
    assert spec["parallelism"] == spec["completions"] >= 1


def test_the_seed_is_the_completion_index(job: dict[str, Any]) -> None:
    env = {e["name"]: e for e in container(job)["env"]}
    seed = env[env_name("seed")]
    assert seed["valueFrom"]["fieldRef"]["fieldPath"] == INDEX_FIELD
    # What the pod of index 5 gets through the downward API becomes its server's seed.
    environ = {name: "5" for name, e in env.items() if _is_index(e)}
    environ.update({name: e["value"] for name, e in env.items() if "value" in e})
    assert resolve({}, environ=environ).seed == 5


def _is_index(entry: dict[str, Any]) -> bool:
    return bool(entry.get("valueFrom", {}).get("fieldRef", {}).get("fieldPath") == INDEX_FIELD)


def test_every_variable_is_a_real_setting(job: dict[str, Any]) -> None:
    known = {env_name(name) for name in FIELDS}
    assert {e["name"] for e in container(job)["env"]} - known == set()


def test_ports_are_the_server_defaults_on_pods_and_service(
    job: dict[str, Any], service: dict[str, Any]
) -> None:
    defaults = ServerConfig().endpoint_ports()
    pod_ports = {p["name"]: p["containerPort"] for p in container(job)["ports"]}
    assert pod_ports == defaults
    assert {p["name"]: (p["port"], p["targetPort"]) for p in service["spec"]["ports"]} == {
        name: (port, name) for name, port in defaults.items()
    }


def test_the_headless_service_names_the_job_pods(
    job: dict[str, Any], service: dict[str, Any]
) -> None:
    template = job["spec"]["template"]
    assert service["spec"]["clusterIP"] == "None"
    assert template["spec"]["subdomain"] == service["metadata"]["name"]
    labels = template["metadata"]["labels"]
    assert service["spec"]["selector"].items() <= labels.items()


def test_runs_as_the_dockerfiles_non_root_user(job: dict[str, Any]) -> None:
    dockerfile = (ROOT / "Dockerfile").read_text()
    uid = re.search(r"useradd\b.*--uid (\d+)", dockerfile)
    assert uid is not None, "the Dockerfile no longer creates its user with --uid"
    pod = job["spec"]["template"]["spec"]["securityContext"]
    assert (pod["runAsNonRoot"], pod["runAsUser"]) == (True, int(uid.group(1)))
    own = container(job)["securityContext"]
    assert (own["allowPrivilegeEscalation"], own["capabilities"]["drop"]) == (False, ["ALL"])


def test_readiness_waits_for_the_robot_port(job: dict[str, Any]) -> None:
    box = container(job)
    assert box["readinessProbe"]["tcpSocket"]["port"] == "robot"
    assert "robot" in {p["name"] for p in box["ports"]}


def test_liveness_is_a_control_request_the_cli_accepts(job: dict[str, Any]) -> None:
    command = container(job)["livenessProbe"]["exec"]["command"]
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    assert command[0] in scripts
    args = _parser().parse_args(command[1:])
    assert (args.command, args.op, args.port) == ("ctl", "get_system", 7102)
    assert args.op in OPS
    assert args.port == ServerConfig().control_port


def test_the_image_tag_is_the_package_version(job: dict[str, Any]) -> None:
    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert container(job)["image"] == f"commserver:{version}"


def test_the_grace_period_outlasts_the_fleets_shutdown(job: dict[str, Any]) -> None:
    grace = job["spec"]["template"]["spec"]["terminationGracePeriodSeconds"]
    assert grace > max(ServerConfig().shutdown_timeout, STOP_WAIT)


def test_the_pod_runs_the_images_fleet_entrypoint(job: dict[str, Any]) -> None:
    # No command or args: the Dockerfile's `commserver fleet --host 0.0.0.0` runs as is.
    assert {"command", "args"} & container(job).keys() == set()
    entrypoint = re.search(r"^ENTRYPOINT (.*)$", (ROOT / "Dockerfile").read_text(), re.M)
    assert entrypoint is not None
    assert json.loads(entrypoint.group(1))[1] == "fleet"


def test_the_fleet_runs_one_worker_per_requested_cpu(job: dict[str, Any]) -> None:
    box = container(job)
    env = {e["name"]: e for e in box["env"]}
    ref = env[env_name("procs")]["valueFrom"]["resourceFieldRef"]
    assert (ref["resource"], ref.get("containerName", box["name"])) == ("requests.cpu", box["name"])
    assert ref.get("divisor", "1") == "1"  # whole CPUs, rounded up by the kubelet
    # What the kubelet puts in the variable for this request becomes the worker count.
    requested = box["resources"]["requests"]["cpu"]
    cpus = math.ceil(int(requested[:-1]) / 1000 if requested.endswith("m") else float(requested))
    assert resolve({}, environ={env_name("procs"): str(cpus)}).procs == cpus >= 2
