"""Checks deploy/kubernetes (run by scripts/proxy.sh): every manifest, and the ConfigMap
deploy/kustomization.yaml makes, against the Kubernetes schemas (kubernetes-validate,
strict: an unknown field fails; the schemas ship with the package, no network); then the
facts the README relies on, read from the manifests; then nginx -t on the proxy's
configuration as the ConfigMap holds it (cluster names pointed at loopback).

    python tests/proxy/check_kubernetes.py deploy
"""

from __future__ import annotations

import copy
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import kubernetes_validate
import yaml

VERSION = "1.37.0"


def validate(resource: dict, where: str) -> None:
    try:
        kubernetes_validate.validate(resource, VERSION, strict=True)
    except kubernetes_validate.ValidationError as error:
        sys.exit(f"{where}: {resource['kind']}/{resource['metadata']['name']}: {error.message}")


def main(deploy: Path) -> None:
    kustomization = yaml.safe_load((deploy / "kustomization.yaml").read_text())
    resources: dict[tuple[str, str], dict] = {}
    for name in kustomization["resources"]:
        for resource in yaml.safe_load_all((deploy / name).read_text()):
            validate(resource, name)
            resources[(resource["kind"], resource["metadata"]["name"])] = resource
    # The ConfigMaps kustomize makes: each file under its base name.
    config_maps = {}
    for generator in kustomization["configMapGenerator"]:
        config_map = {
            "apiVersion": "v1", "kind": "ConfigMap",
            "metadata": {"name": generator["name"], "namespace": generator["namespace"]},
            "data": {Path(f).name: (deploy / f).read_text() for f in generator["files"]},
        }
        validate(config_map, "configMapGenerator")
        config_maps[generator["name"]] = config_map
    config_map = config_maps["grasp-force-proxy"]
    templates = config_maps["grasp-force-proxy-templates"]

    # The validator is strict: a misspelt field fails.
    broken = copy.deepcopy(resources[("StatefulSet", "grasp-force")])
    broken["spec"]["template"]["spec"]["containers"][0]["readinesProbe"] = {}
    try:
        kubernetes_validate.validate(broken, VERSION, strict=True)
    except kubernetes_validate.ValidationError:
        pass
    else:
        sys.exit("the validator took a misspelt field")

    facts(resources, config_map, templates)
    # The files nginx reads in the pod: the ConfigMap's, and the template as the image's
    # entrypoint fills it in (a loopback address standing in for the pod's).
    filled = {name.removesuffix(".template"): text.replace("${POD_IP}", "127.0.0.1")
              for name, text in templates["data"].items()}
    nginx_accepts(config_map["data"], filled)
    print(f"deploy/kubernetes: {len(resources) + len(config_maps)} resources valid against Kubernetes {VERSION}; "
          "the README's facts hold; nginx -t accepts the proxy's ConfigMap")


def check(condition: bool, fact: str) -> None:
    if not condition:
        sys.exit(f"deploy/kubernetes: not so: {fact}")


def facts(resources: dict, config_map: dict, templates: dict) -> None:
    namespace = "grasp-force"
    replicas = resources[("StatefulSet", "grasp-force")]
    pod = replicas["spec"]["template"]
    [container] = pod["spec"]["containers"]
    args = dict(arg.removeprefix("--").split("=", 1) for arg in container["args"])
    ports = {port["name"]: port["containerPort"] for port in container["ports"]}
    env = {var["name"]: var for var in container.get("env", [])}
    check(all(r["metadata"].get("namespace") == namespace
              for r in resources.values() if r["kind"] != "Namespace"), "one namespace")
    # Node ids are pod names, each with a DNS name through the headless Service.
    check(env["GRASP_FORCE_NODE_ID"]["valueFrom"]["fieldRef"]["fieldPath"] == "metadata.name",
          "the node id is the pod's name (downward API)")
    headless = resources[("Service", replicas["spec"]["serviceName"])]
    check(headless["spec"]["clusterIP"] == "None", "the StatefulSet's Service is headless")
    check(not headless["spec"].get("publishNotReadyAddresses", False),
          "only ready pods resolve")
    # Probes on the probe listener: readiness /readyz, liveness /healthz.
    check(args["probe-addr"].endswith(f":{ports['probes']}"), "--probe-addr is the probes port")
    check(args["addr"].endswith(f":{ports['http']}"), "--addr is the http port")
    check(container["readinessProbe"]["httpGet"]["path"] == "/readyz", "readiness is /readyz")
    check(container["livenessProbe"]["httpGet"]["path"] == "/healthz", "liveness is /healthz")
    for probe in ("readinessProbe", "livenessProbe"):
        check(container[probe]["httpGet"]["port"] == "probes", f"{probe} on the probes port")
    # The termination grace covers the preStop pause and the server's own grace.
    pause = container["lifecycle"]["preStop"]["sleep"]["seconds"]
    grace = int(args["shutdown-grace-secs"])
    check(pod["spec"]["terminationGracePeriodSeconds"] > pause + grace + 1,
          "terminationGracePeriodSeconds is above the preStop pause plus --shutdown-grace-secs")
    check({"requests", "limits"} <= set(container["resources"]), "resources set")
    # Each pod's jobs on a volume of its own, where --data-dir points.
    claims = {claim["metadata"]["name"] for claim in replicas["spec"].get("volumeClaimTemplates", [])}
    mounts = {mount["name"]: mount["mountPath"] for mount in container.get("volumeMounts", [])}
    data_dir = env.get("GRASP_FORCE_DATA_DIR", {}).get("value")
    check(data_dir is not None and any(mounts.get(claim) == data_dir for claim in claims),
          "GRASP_FORCE_DATA_DIR is on a volumeClaimTemplates volume")
    labels = pod["metadata"]["labels"]
    for kind, name in [("Service", "grasp-force"), ("Service", headless["metadata"]["name"])]:
        check(resources[(kind, name)]["spec"]["selector"].items() <= labels.items(),
              f"{kind}/{name} selects the replicas")
    hpa = resources[("HorizontalPodAutoscaler", "grasp-force")]
    check(hpa["spec"]["scaleTargetRef"] == {"apiVersion": "apps/v1", "kind": "StatefulSet",
                                             "name": "grasp-force"}, "the HPA scales the replicas")
    check([m["resource"]["name"] for m in hpa["spec"]["metrics"]] == ["cpu"], "the HPA is on CPU")
    pdb = resources[("PodDisruptionBudget", "grasp-force")]
    check(pdb["spec"]["selector"]["matchLabels"].items() <= labels.items(), "the PDB covers the replicas")
    # The proxy mounts the ConfigMap; its fleet file names the Services above.
    proxy = resources[("Deployment", "grasp-force-proxy")]["spec"]["template"]["spec"]
    check(any(v.get("configMap", {}).get("name") == config_map["metadata"]["name"]
              for v in proxy["volumes"]), "the proxy mounts its ConfigMap")
    fleet = config_map["data"]["fleet.conf"]
    service_host = f"grasp-force.{namespace}.svc.cluster.local:8080"
    check(service_host in fleet, "stateless work goes to the grasp-force Service")
    pods_domain = f".{headless['metadata']['name']}.{namespace}.svc.cluster.local:8080"
    check(pods_domain in fleet, "job paths go to pods by name through the headless Service")
    pattern = re.search(r'"~\^(grasp-force)-\[0-9\]', fleet)
    check(pattern is not None and pattern.group(1) == replicas["metadata"]["name"],
          "only the StatefulSet's pod names are routed")
    # The proxy listens on its pod's address and container port, not every interface:
    # the routing includes the listen file the image's entrypoint makes from the template.
    routes = config_map["data"]["grasp-force.conf"]
    check(not re.search(r"^\s*listen\b", routes, re.M)
          and routes.count("include grasp-force-listen.conf;") == 1,
          "the routing takes its listen address from grasp-force-listen.conf")
    listen = [line.strip() for line in templates["data"]["grasp-force-listen.conf.template"].splitlines()
              if line.strip() and not line.lstrip().startswith("#")]
    check(listen == ["listen ${POD_IP}:8080;"], "the proxy listens on ${POD_IP}:8080 only")
    [nginx] = proxy["containers"]
    check(any(p["containerPort"] == 8080 for p in nginx["ports"]), "8080 is the proxy's container port")
    proxy_env = {var["name"]: var for var in nginx["env"]}
    check(proxy_env["POD_IP"]["valueFrom"]["fieldRef"]["fieldPath"] == "status.podIP",
          "POD_IP is the pod's address (downward API)")
    check(proxy_env["NGINX_ENVSUBST_FILTER"]["value"] == "^POD_IP$",
          "the entrypoint substitutes POD_IP alone (nginx's $variables stay)")
    # nginx resolves a relative include against its main file's directory, /etc/nginx.
    check(proxy_env["NGINX_ENVSUBST_OUTPUT_DIR"]["value"] == "/etc/nginx",
          "the filled-in listen file lands where the routing includes it from")
    check(any(v.get("configMap", {}).get("name") == templates["metadata"]["name"]
              for v in proxy["volumes"])
          and any(m["mountPath"] == "/etc/nginx/templates" for m in nginx["volumeMounts"]),
          "the template is mounted where the image's entrypoint reads templates")


def nginx_accepts(conf_d: dict[str, str], beside: dict[str, str]) -> None:
    """nginx -t on the pod's layout: the ConfigMap's files in conf.d/, included at the
    http level as the image's main file includes them (conf.d/*.conf), and the filled-in
    templates beside the main file, where relative includes are resolved."""
    nginx = os.environ.get("NGINX_BIN") or shutil.which("nginx")
    if not nginx:
        sys.exit("no nginx to check the proxy's configuration with")
    with tempfile.TemporaryDirectory() as prefix:
        root = Path(prefix)
        for sub in ("conf/conf.d", "logs", "temp"):
            (root / sub).mkdir(parents=True)
        for name, text in beside.items():
            (root / "conf" / name).write_text(text)
        for name, text in conf_d.items():
            # Cluster names do not resolve here: loopback stands in for them.
            # (A name after a variable, resolved per request, stays a name.)
            text = re.sub(r"(?<=\$grasp_node)\.[a-z0-9.-]+\.svc\.cluster\.local", ".localhost", text)
            text = re.sub(r"(?<![a-z0-9_.-])[a-z0-9.-]+\.svc\.cluster\.local", "127.0.0.1", text)
            (root / "conf" / "conf.d" / name).write_text(text)
        (root / "conf" / "nginx.conf").write_text(
            "pid nginx.pid; error_log logs/error.log;\nevents {}\n"
            "http { client_body_temp_path temp/body; proxy_temp_path temp/proxy;\n"
            "include conf.d/*.conf;\n}\n")
        subprocess.run([nginx, "-t", "-q", "-p", prefix, "-c", str(root / "conf" / "nginx.conf")],
                       check=True)


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "deploy"))
