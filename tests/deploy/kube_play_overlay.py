#!/usr/bin/env python3
"""Turns `kubectl kustomize deploy/k8s` into what `podman kube play` (4.3) runs on one machine.

Podman plays Pods, Deployments, PersistentVolumeClaims and ConfigMaps; it has no StatefulSet,
Secret, Service or PodDisruptionBudget, no cluster DNS, and the test's network rule is 127.0.0.1
only. So, and nothing else:
  * the learner's StatefulSet becomes a one-replica Deployment, its volumeClaimTemplate a
    PersistentVolumeClaim of the same name (podman makes it a named volume, kept across restarts);
  * the Secret volumes become hostPath folders holding the same files (the test writes them);
  * every pod uses the host's network (so no port mappings: containerPorts go, probes name the
    port by number), the learner binds 127.0.0.1 on the free ports given, the actors reach it
    there (not through the Service's DNS name), and they serve no metrics port (two actors on one
    network cannot share 9101);
  * the image is the test's, resources are dropped (requests of 4 and 2 CPUs on a 2-core machine);
  * the ConfigMap's run.pbtxt is the test's short config; Namespace, Service and PDB are dropped;
  * the Deployments, the claim and the ConfigMap get --suffix (default -test), so that the pods and
    volumes are the test's.
usage: kube_play_overlay.py RENDERED.yaml OUT.yaml --image IMG --keys DIR --config FILE
       --ports TRAJECTORY,WEIGHTS,CONTROL,METRICS,LOCAL_CONTROL --actors N
"""
import argparse
import sys

import yaml


def arg_value(args, flag):
    for a in args:
        if a.startswith(flag + "="):
            return a.split("=", 1)[1]
    return None


def set_arg(args, flag, value):
    out = [a for a in args if not a.startswith(flag + "=")]
    out.append(f"{flag}={value}")
    return out


def main():
    p = argparse.ArgumentParser()
    p.add_argument("rendered")
    p.add_argument("out")
    p.add_argument("--image", required=True)
    p.add_argument("--keys", required=True, help="folder with learner/, allow/ and actor/ key folders")
    p.add_argument("--config", required=True)
    p.add_argument("--ports", required=True)
    p.add_argument("--actors", type=int, default=2)
    p.add_argument("--suffix", default="-test", help="appended to the Deployments' and claims' names")
    a = p.parse_args()
    trajectory, weights, control, metrics, local = a.ports.split(",")
    docs = [d for d in yaml.safe_load_all(open(a.rendered)) if d]
    kinds = sorted({d["kind"] for d in docs})
    expected = {"ConfigMap", "Deployment", "Namespace", "PodDisruptionBudget", "Service", "StatefulSet"}
    if set(kinds) != expected:
        sys.exit(f"kube_play_overlay: the rendered manifests have kinds {kinds}, expected {sorted(expected)}")
    out = []
    secret_dirs = {"learner-key": "learner", "allow": "allow", "actor-key": "actor"}
    for d in docs:
        kind = d["kind"]
        if kind in ("Namespace", "Service", "PodDisruptionBudget"):
            continue
        if kind == "ConfigMap":
            d["data"]["run.pbtxt"] = open(a.config).read()
            d["metadata"].pop("namespace", None)
            d["metadata"]["name"] += a.suffix
            out.append(d)
            continue
        spec = d["spec"]
        pod = spec["template"]["spec"]
        pod["hostNetwork"] = True
        for v in pod.get("volumes", []):
            if "configMap" in v:
                v["configMap"]["name"] += a.suffix
            if "secret" in v:
                name = v["name"]
                if name not in secret_dirs:
                    sys.exit(f"kube_play_overlay: unknown secret volume {name}")
                del v["secret"]
                v["hostPath"] = {"path": f"{a.keys}/{secret_dirs[name]}", "type": "Directory"}
        for c in pod["containers"]:
            c["image"] = a.image
            c.pop("resources", None)
            args = c.get("args", [])
            if args and args[0] == "avdrl-learner":
                args = set_arg(args, "--trajectory-bind", f"tcp://127.0.0.1:{trajectory}")
                args = set_arg(args, "--weights-bind", f"tcp://127.0.0.1:{weights}")
                args = set_arg(args, "--control-bind", f"tcp://127.0.0.1:{control}")
                args = set_arg(args, "--metrics-bind", f"127.0.0.1:{metrics}")
                # Host networking has no port mappings: the probes name the metrics port by number.
                c.pop("ports", None)
                for probe in ("livenessProbe", "readinessProbe"):
                    if probe in c:
                        c[probe]["httpGet"]["port"] = int(metrics)
            elif args and args[0] == "avdrl-evaluator":
                args = set_arg(args, "--follow", f"tcp://127.0.0.1:{local}")
                c.pop("ports", None)
            elif args and args[0] == "avdrl-actor":
                args = set_arg(args, "--learner", f"tcp://127.0.0.1:{control}")
                args = [x for x in args if not x.startswith("--metrics-bind=")]
                c.pop("ports", None)
                c.pop("livenessProbe", None)
                c.pop("readinessProbe", None)
            c["args"] = args
        if kind == "StatefulSet":
            claims = spec.pop("volumeClaimTemplates", [])
            for t in claims:
                claim_name = f"{d['metadata']['name']}-{t['metadata']['name']}{a.suffix}"
                out.append({"apiVersion": "v1", "kind": "PersistentVolumeClaim",
                            "metadata": {"name": claim_name}, "spec": t["spec"]})
                pod.setdefault("volumes", []).append(
                    {"name": t["metadata"]["name"], "persistentVolumeClaim": {"claimName": claim_name}})
            for k in ("serviceName", "podManagementPolicy", "updateStrategy", "persistentVolumeClaimRetentionPolicy"):
                spec.pop(k, None)
            d["kind"] = "Deployment"
            spec["replicas"] = 1
        else:
            spec["replicas"] = a.actors
        d["metadata"].pop("namespace", None)
        d["metadata"]["name"] += a.suffix  # pods avdrl-learner-test-pod-0, avdrl-actor-test-pod-K
        out.append(d)
    # PVCs and ConfigMaps before the Deployments that use them.
    order = {"PersistentVolumeClaim": 0, "ConfigMap": 1, "Deployment": 2}
    out.sort(key=lambda d: order[d["kind"]])
    with open(a.out, "w") as f:
        yaml.safe_dump_all(out, f, sort_keys=False)


if __name__ == "__main__":
    main()
