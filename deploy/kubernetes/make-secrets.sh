#!/usr/bin/env bash
# Makes the farm's CURVE keys with `lumenfarm keygen` and prints the two Secrets that
# coordinator.yaml, workers.yaml and render-job.yaml mount:
#   lumenfarm-coordinator-key: coordinator.key (the coordinator's secret key; only the
#     coordinator pod mounts it) and coordinator.pub;
#   lumenfarm-client-key: client.key and client.pub (the workers and `submit` connect with
#     this pair; the coordinator mounts client.pub as authorized/client.pub).
#
#   deploy/kubernetes/make-secrets.sh > secrets.yaml && kubectl apply -f secrets.yaml
#   (or with kubectl only: kubectl -n lumenfarm create secret generic
#    lumenfarm-coordinator-key --from-file=KEYDIR/coordinator.key --from-file=KEYDIR/coordinator.pub)
#
# The keys are made in a temporary folder and removed; keep secrets.yaml as secret as the
# keys. LUMENFARM_BIN names the binary (default: lumenfarm on PATH).
set -euo pipefail
bin="${LUMENFARM_BIN:-lumenfarm}"
ns="${LUMENFARM_NAMESPACE:-lumenfarm}"
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
"$bin" keygen "$dir" --name coordinator > /dev/null
"$bin" keygen "$dir" --name client > /dev/null
b64() { base64 -w0 < "$1"; }
secret() {  # NAME FILE...
  local name=$1 f
  shift
  printf -- '---\napiVersion: v1\nkind: Secret\nmetadata:\n  name: %s\n  namespace: %s\n' "$name" "$ns"
  printf '  labels:\n    app.kubernetes.io/part-of: lumenfarm\ntype: Opaque\ndata:\n'
  for f in "$@"; do printf '  %s: %s\n' "$f" "$(b64 "$dir/$f")"; done
}
echo "# CURVE keys for lumenfarm, made by deploy/kubernetes/make-secrets.sh on $(date -u +%F)."
secret lumenfarm-coordinator-key coordinator.key coordinator.pub
secret lumenfarm-client-key client.key client.pub
