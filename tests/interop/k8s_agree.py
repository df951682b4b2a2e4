"""The study's shard count, said four times in deploy/k8s/, said alike:
the Indexed Job's completions, its SHARDS variable, the merge Job's file
pattern (`-of-N.`), and a parallelism of at most N. Exits 1 naming the
file and field that disagree."""

import re
import sys
from pathlib import Path

import yaml


def fail(message: str) -> None:
    print(f"error: {message}")
    sys.exit(1)


folder = Path(sys.argv[1])
docs = {p: list(yaml.safe_load_all(p.read_text())) for p in sorted(folder.glob("*.yaml"))}
indexed = [(p, d) for p, ds in docs.items() for d in ds if d and d["spec"].get("completionMode") == "Indexed"]
if len(indexed) != 1:
    fail(f"{folder}: {len(indexed)} Indexed Jobs, expected the one study Job")
path, job = indexed[0]
spec = job["spec"]
n = spec["completions"]
container = spec["template"]["spec"]["containers"][0]
env = {e["name"]: e.get("value") for e in container.get("env", [])}
if str(env.get("SHARDS")) != str(n):
    fail(f"{path}: env SHARDS = {env.get('SHARDS')!r} but completions = {n}")
if spec.get("parallelism", n) > n:
    fail(f"{path}: parallelism {spec['parallelism']} exceeds completions {n}")
if "$((JOB_COMPLETION_INDEX + 1))/$SHARDS" not in " ".join(container["args"]):
    fail(f"{path}: the shard is not JOB_COMPLETION_INDEX + 1 of SHARDS")
merges = [(p, d) for p, ds in docs.items() for d in ds if d and "merge" in " ".join(d["spec"]["template"]["spec"]["containers"][0].get("args", []))]
if not merges:
    fail(f"{folder}: no merge Job")
for p, d in merges:
    args = " ".join(d["spec"]["template"]["spec"]["containers"][0]["args"])
    found = re.findall(r"-of-(\d+)\.", args)
    if found != [str(n)]:
        fail(f"{p}: the merge reads shards -of-{found} but the study Job has {n}")
print(f"{path.name}: {n} shards, said alike by completions, SHARDS, parallelism {spec.get('parallelism', n)} and the merge")
