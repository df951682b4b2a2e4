#!/usr/bin/env bash
# The Kubernetes manifests under deploy/k8s/ (deploy/README.md): each valid
# against Kubernetes 1.37's schemas with unknown fields refused
# (kubernetes-validate --strict, from PyPI), and the study's shard count
# said alike wherever it is said (tests/interop/k8s_agree.py). Fails if the
# validator cannot be installed.
set -euo pipefail
cd "$(dirname "$0")/../.."
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
python3 -m venv "$work/venv"
"$work/venv/bin/pip" install --quiet kubernetes-validate==1.37.0 pyyaml \
  || { echo "error: cannot install kubernetes-validate from PyPI"; exit 1; }
"$work/venv/bin/kubernetes-validate" --strict -k 1.37.0 deploy/k8s/*.yaml
"$work/venv/bin/python" tests/interop/k8s_agree.py deploy/k8s
# The check bites: a manifest with a field Kubernetes does not know, and
# one whose SHARDS disagrees with its completions, are refused.
sed 's/^  completionMode: Indexed/  completionMode: Indexed\n  completionz: 3/' deploy/k8s/study-job.yaml > "$work/unknown.yaml"
if "$work/venv/bin/kubernetes-validate" --strict -k 1.37.0 --quiet "$work/unknown.yaml" > /dev/null 2>&1; then
  echo "error: kubernetes-validate --strict passed an unknown field"; exit 1
fi
mkdir "$work/disagree"
cp deploy/k8s/merge-job.yaml "$work/disagree/"
sed 's/value: "100"/value: "99"/' deploy/k8s/study-job.yaml > "$work/disagree/study-job.yaml"
if "$work/venv/bin/python" tests/interop/k8s_agree.py "$work/disagree" > /dev/null; then
  echo "error: the agreement check passed SHARDS 99 against 100 completions"; exit 1
fi
echo "k8s manifests passed"
