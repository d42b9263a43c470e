#!/usr/bin/env python3
"""The training Jobs of docker/k8s/training, checked and then run as Kubernetes would run them.

No API server is reachable here, so the manifests are read with python3-yaml: the Indexed Jobs
must agree with the ConfigMap's SHARDS, every pod must take the ConfigMap's flags and mount the
volume at /work. Then each Job's container command runs locally through /bin/sh with the
environment Kubernetes gives it (JOB_COMPLETION_INDEX, the ConfigMap's keys, CPUS), every shard
of a step at once, on a small synthetic data set, with /work mapped to a temporary directory:
every pod must exit 0, and the fit must read every sample from the shards' cache.

Usage: k8s_training_test.py REPO_DIR GSH_TRAIN_BINARY
"""

import math
import os
import random
import subprocess
import sys
import tempfile

import yaml

repo, train_binary = sys.argv[1], sys.argv[2]
manifests = os.path.join(repo, "docker", "k8s", "training")
failures = []


def check(condition, message):
    if not condition:
        failures.append(message)
        print("FAIL:", message)
    return condition


def load(name):
    with open(os.path.join(manifests, name)) as f:
        return [d for d in yaml.safe_load_all(f) if d is not None]


volume_docs = load("volume.yaml")
config = next(d for d in volume_docs if d["kind"] == "ConfigMap")
claim = next(d for d in volume_docs if d["kind"] == "PersistentVolumeClaim")
check("ReadWriteMany" in claim["spec"]["accessModes"], "the volume must be ReadWriteMany (shards on many nodes)")
shards = int(config["data"]["SHARDS"])
flags = config["data"]["TRAIN_FLAGS"]
check("--cache /work/cache" in flags, "TRAIN_FLAGS must name the cache on the volume")
check("--shard" not in flags and "--out" not in flags, "TRAIN_FLAGS must leave --shard and --out to the Jobs")

steps = []
for name, indexed in (("1-local-features.yaml", True), ("2-descriptors.yaml", True), ("3-fit.yaml", False)):
    (job,) = load(name)
    check(job["kind"] == "Job", f"{name}: a Job")
    spec = job["spec"]
    pod = spec["template"]["spec"]
    (container,) = pod["containers"]
    if indexed:
        check(spec.get("completionMode") == "Indexed", f"{name}: completionMode Indexed")
        check(spec.get("completions") == shards, f"{name}: completions {spec.get('completions')} != SHARDS {shards}")
        check(1 <= spec.get("parallelism", 1) <= shards, f"{name}: parallelism within 1..SHARDS")
    env = {}
    for e in container["env"]:
        ref = e.get("valueFrom", {}).get("configMapKeyRef")
        if ref:
            check(ref["name"] == config["metadata"]["name"], f"{name}: {e['name']} from the training ConfigMap")
            env[e["name"]] = config["data"][ref["key"]]
        elif e.get("valueFrom", {}).get("resourceFieldRef"):
            env[e["name"]] = "1"  # limits.cpu, divisor 1
    check("TRAIN_FLAGS" in env, f"{name}: TRAIN_FLAGS from the ConfigMap")
    mounts = {m["name"]: m["mountPath"] for m in container["volumeMounts"]}
    claims = {v["name"]: v.get("persistentVolumeClaim", {}).get("claimName") for v in pod["volumes"]}
    check(any(path == "/work" and claims.get(v) == claim["metadata"]["name"] for v, path in mounts.items()),
          f"{name}: the training volume at /work")
    check(pod["securityContext"].get("runAsNonRoot") is True, f"{name}: runAsNonRoot")
    check(container["command"] == ["/bin/sh", "-c"] and len(container["args"]) == 1, f"{name}: one sh -c command")
    steps.append((name, indexed, container["args"][0], env))


def write_mesh(path, vertices, faces):
    with open(path, "w") as f:
        for v in vertices:
            f.write("v %.6f %.6f %.6f\n" % v)
        for a, b, c in faces:
            f.write("f %d %d %d\n" % (a + 1, b + 1, c + 1))


def box(sx, sy, sz):
    v = [(x * sx, y * sy, z * sz) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return v, [t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))]


def prism(radius, height, sides=24):
    v = [(radius * math.cos(2 * math.pi * k / sides), radius * math.sin(2 * math.pi * k / sides), z)
         for z in (-height, height) for k in range(sides)]
    v += [(0.0, 0.0, -height), (0.0, 0.0, height)]
    f = []
    for k in range(sides):
        n = (k + 1) % sides
        f += [(k, n, sides + n), (k, sides + n, sides + k), (2 * sides, n, k), (2 * sides + 1, sides + k, sides + n)]
    return v, f


def sphere(radius, rings=12, segments=24):
    v = [(0.0, 0.0, radius)]
    for i in range(1, rings):
        t = math.pi * i / rings
        v += [(radius * math.sin(t) * math.cos(2 * math.pi * k / segments),
               radius * math.sin(t) * math.sin(2 * math.pi * k / segments), radius * math.cos(t))
              for k in range(segments)]
    v.append((0.0, 0.0, -radius))
    f = []
    last = len(v) - 1
    for k in range(segments):
        f.append((0, 1 + k, 1 + (k + 1) % segments))
        base = 1 + (rings - 2) * segments
        f.append((last, base + (k + 1) % segments, base + k))
    for i in range(rings - 2):
        for k in range(segments):
            a, b = 1 + i * segments + k, 1 + i * segments + (k + 1) % segments
            f += [(a, a + segments, b), (b, a + segments, b + segments)]
    return v, f


with tempfile.TemporaryDirectory(prefix="gsh-k8s-") as work:
    rng = random.Random(16)
    for cls, make in (("box", lambda: box(rng.uniform(0.5, 1), rng.uniform(1, 2), rng.uniform(2, 3))),
                      ("cylinder", lambda: prism(rng.uniform(0.5, 1), rng.uniform(1.5, 3))),
                      ("sphere", lambda: sphere(rng.uniform(0.8, 1.5)))):
        os.makedirs(os.path.join(work, "data", cls))
        for i in range(3):
            write_mesh(os.path.join(work, "data", cls, f"{cls}{i}.obj"), *make())
    bin_dir = os.path.join(work, "bin")
    os.makedirs(bin_dir)
    os.symlink(os.path.abspath(train_binary), os.path.join(bin_dir, "gsh-train"))

    def run(command, env, index=None):
        full = dict(os.environ, PATH=bin_dir + ":" + os.environ.get("PATH", "/usr/bin:/bin"))
        full.update({k: v.replace("/work", work) for k, v in env.items()})
        if index is not None:
            full["JOB_COMPLETION_INDEX"] = str(index)
        return subprocess.Popen(["/bin/sh", "-c", command.replace("/work", work)], env=full,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)

    for name, indexed, command, env in steps:
        pods = [run(command, env, i) for i in range(shards)] if indexed else [run(command, env)]
        for i, pod in enumerate(pods):
            out, _ = pod.communicate(timeout=600)
            if not check(pod.returncode == 0, f"{name}: pod {i} exited {pod.returncode}"):
                print(out[-2000:])
            elif not indexed:
                check(" 0 misses" in out, f"{name}: the fit computed samples the shards had not written:\n{out}")
                check("samples    117 (skipped 0)" in out, f"{name}: 9 meshes x 13 samples (the complete cloud and 12 views) expected:\n{out}")
                print(out[out.find("samples"):].strip())
        print(f"{name}: {len(pods)} pod(s) done")
    check(os.path.getsize(os.path.join(work, "models", "model.gshm")) > 0, "the fit wrote /work/models/model.gshm")

print("FAILED" if failures else "PASSED", f"({len(failures)} failures)")
sys.exit(1 if failures else 0)
