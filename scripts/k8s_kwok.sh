#!/usr/bin/env bash
# A real Kubernetes API server on loopback with simulated nodes, and the digital-eye
# manifests applied, rolled out, rolled again and drained on it (issue 13, item 1).
#
#   bash scripts/k8s_kwok.sh [OVERLAY]        # OVERLAY: production (default) or small
#
# etcd (Debian's etcd-server), kube-apiserver, kube-controller-manager and kube-scheduler
# (built from the k8s.io/kubernetes Go module by scripts/k8s_build.sh, which runs first when
# the binaries are missing: 20-40 min cold) and kwok (two fake nodes: the node agents are
# simulated, no container runs) -- every one of them listening on 127.0.0.1 only. Then:
#
#   1. server-side dry-run of the rendered overlay (admission, Pod Security "restricted");
#   2. apply, and wait for the rollout (every replica Ready on the fake nodes);
#   3. a rolling update (kubectl rollout restart) to completion;
#   4. a drain of one node: evictions go through the PodDisruptionBudget, which refuses
#      those that would take more than maxUnavailable pods at once (kubectl retries them).
#
# Nothing is sent to a pod: kwok only writes pod status. Everything is torn down at the
# end (or on failure). Needs root only for apt-get (etcd-server, kubectl, openssl).
# Environment: K8S_BIN_DIR (where k8s_build.sh put the binaries), K8S_VERSION.
set -Eeuo pipefail

REPO=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
OVERLAY=${1:-production}
K8S_VERSION=${K8S_VERSION:-1.37.3}
BIN=${K8S_BIN_DIR:-${XDG_CACHE_HOME:-$HOME/.cache}/digital-eye/k8s-$K8S_VERSION}/bin
T0=$(date +%s)
PIDS=()
STATE=
log() { printf '[k8s-kwok +%3ss] %s\n' "$(($(date +%s) - T0))" "$*"; }
fail() { log "FAIL: $*"; exit 1; }
cleanup() {
    local rc=$?
    set +e
    # one at a time, last started first (etcd last: the apiserver needs it to stop cleanly)
    for ((i = ${#PIDS[@]} - 1; i >= 0; i--)); do
        kill "${PIDS[i]}" 2>/dev/null
        timeout 20 tail --pid="${PIDS[i]}" -f /dev/null 2>/dev/null || kill -9 "${PIDS[i]}" 2>/dev/null
        wait "${PIDS[i]}" 2>/dev/null
    done
    if ((rc != 0)) && [[ -n $STATE ]]; then
        for f in "$STATE"/*.log; do echo "---- $(basename "$f") (last 15 lines)"; tail -15 "$f"; done
    fi
    [[ -n $STATE ]] && rm -rf "$STATE"
    return "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

[[ -d $REPO/deploy/kubernetes/overlays/$OVERLAY ]] || fail "no overlay deploy/kubernetes/overlays/$OVERLAY"
need=()
command -v etcd >/dev/null || need+=(etcd-server)
command -v kubectl >/dev/null || need+=(kubectl)
command -v openssl >/dev/null || need+=(openssl)
if ((${#need[@]})); then
    log "apt-get install ${need[*]}"
    apt-get update -q >/dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y -q "${need[@]}" >/dev/null \
        || fail "apt-get install ${need[*]} failed"
fi
for b in kube-apiserver kube-controller-manager kube-scheduler kwok ../kwok-stages.yaml; do
    if [[ ! -e $BIN/$b ]]; then
        log "no $b in $BIN: building with scripts/k8s_build.sh"
        K8S_BIN_DIR=$(dirname "$BIN") K8S_VERSION=$K8S_VERSION bash "$REPO/scripts/k8s_build.sh" \
            || fail "scripts/k8s_build.sh failed"
        break
    fi
done
log "$(etcd --version | head -1), kube-apiserver $("$BIN/kube-apiserver" --version | cut -d' ' -f2), $("$BIN/kwok" --version 2>&1 | head -1), kubectl $(kubectl version --client 2>/dev/null | head -1 | awk '{print $3}')"

STATE=$(mktemp -d /var/tmp/digital-eye-k8s.XXXXXX)
port() { python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
ETCD=$(port); PEER=$(port); API=$(port); CM=$(port); SCHED=$(port)
TOKEN=$(openssl rand -hex 16)
echo "$TOKEN,admin,admin,system:masters" >"$STATE/tokens.csv"
openssl genrsa -out "$STATE/sa.key" 2048 2>/dev/null
openssl rsa -in "$STATE/sa.key" -pubout -out "$STATE/sa.pub" 2>/dev/null
KUBECONFIG=$STATE/kubeconfig
export KUBECONFIG
kubectl config set-cluster loop --server "https://127.0.0.1:$API" --insecure-skip-tls-verify=true >/dev/null
kubectl config set-credentials admin --token "$TOKEN" >/dev/null
kubectl config set-context loop --cluster loop --user admin >/dev/null
kubectl config use-context loop >/dev/null

start() {  # start NAME CMD...: in the background, output in $STATE/NAME.log
    local name=$1
    shift
    "$@" >"$STATE/$name.log" 2>&1 &
    PIDS+=($!)
}
start etcd etcd --name loop --data-dir "$STATE/etcd" \
    --listen-client-urls "http://127.0.0.1:$ETCD" --advertise-client-urls "http://127.0.0.1:$ETCD" \
    --listen-peer-urls "http://127.0.0.1:$PEER" --initial-advertise-peer-urls "http://127.0.0.1:$PEER" \
    --initial-cluster "loop=http://127.0.0.1:$PEER"
# --endpoint-reconciler-type=none: with a 127.0.0.1 advertise address the apiserver would
# otherwise refuse to write the loopback address into the default/kubernetes endpoints.
# The Service range is only where ClusterIPs are allocated from: nothing routes to them here.
start kube-apiserver "$BIN/kube-apiserver" --etcd-servers "http://127.0.0.1:$ETCD" \
    --bind-address 127.0.0.1 --advertise-address 127.0.0.1 --secure-port "$API" \
    --cert-dir "$STATE/certs" --token-auth-file "$STATE/tokens.csv" --authorization-mode Node,RBAC \
    --service-account-issuer https://kubernetes.default.svc.cluster.local \
    --service-account-key-file "$STATE/sa.pub" --service-account-signing-key-file "$STATE/sa.key" \
    --service-cluster-ip-range 10.96.0.0/16 --endpoint-reconciler-type none
deadline=$(($(date +%s) + 120))
until kubectl get --raw /readyz >/dev/null 2>&1; do
    (($(date +%s) < deadline)) || fail "kube-apiserver not ready within 120 s"
    sleep 1
done
log "kube-apiserver ready on 127.0.0.1:$API (etcd on 127.0.0.1:$ETCD)"
start kube-controller-manager "$BIN/kube-controller-manager" --kubeconfig "$KUBECONFIG" \
    --bind-address 127.0.0.1 --secure-port "$CM" --leader-elect=false \
    --service-account-private-key-file "$STATE/sa.key" --use-service-account-credentials=false
start kube-scheduler "$BIN/kube-scheduler" --kubeconfig "$KUBECONFIG" \
    --bind-address 127.0.0.1 --secure-port "$SCHED" --leader-elect=false
# kwok serves nothing (no --server-address): it only writes node and pod status through
# the apiserver; the pod IPs it writes are labels from its default CIDR, never reached.
start kwok "$BIN/kwok" --kubeconfig "$KUBECONFIG" \
    --config "$BIN/../kwok-stages.yaml" \
    --manage-all-nodes=false --manage-nodes-with-annotation-selector=kwok.x-k8s.io/node=fake

for i in 0 1; do
    kubectl apply -f - >/dev/null <<EOF
apiVersion: v1
kind: Node
metadata:
  name: kwok-node-$i
  annotations:
    kwok.x-k8s.io/node: fake
    node.alpha.kubernetes.io/ttl: "0"
  labels:
    kubernetes.io/hostname: kwok-node-$i
    kubernetes.io/os: linux
    kubernetes.io/arch: amd64
    type: kwok
status:
  allocatable: {cpu: "8", memory: 32Gi, pods: "110"}
  capacity: {cpu: "8", memory: 32Gi, pods: "110"}
EOF
done
kubectl wait --for=condition=Ready node/kwok-node-0 node/kwok-node-1 --timeout=120s >/dev/null \
    || fail "the kwok nodes did not turn Ready"
echo "\$ kubectl get nodes"
kubectl get nodes -o wide | cut -c1-100

NS=$(kubectl kustomize "$REPO/deploy/kubernetes/overlays/$OVERLAY" | awk '/^  namespace: /{print $2; exit}')
NS=${NS:-default}
echo
echo "\$ kubectl apply --server-side --dry-run=server -k deploy/kubernetes/overlays/$OVERLAY"
# the Namespace must exist before objects in it can be dry-run: create it first for real
kubectl create namespace "$NS" --dry-run=client -o yaml | kubectl apply -f - >/dev/null
kubectl apply --server-side --dry-run=server -k "$REPO/deploy/kubernetes/overlays/$OVERLAY"
echo
echo "\$ kubectl apply --server-side -k deploy/kubernetes/overlays/$OVERLAY"
kubectl apply --server-side --force-conflicts -k "$REPO/deploy/kubernetes/overlays/$OVERLAY"
echo
echo "\$ kubectl -n $NS rollout status deployment/digital-eye"
kubectl -n "$NS" rollout status deployment/digital-eye --timeout=180s
kubectl -n "$NS" get deployment,pods,pdb,hpa -o wide 2>/dev/null | cut -c1-120
echo
echo "\$ kubectl -n $NS rollout restart deployment/digital-eye && kubectl -n $NS rollout status deployment/digital-eye"
kubectl -n "$NS" rollout restart deployment/digital-eye
kubectl -n "$NS" rollout status deployment/digital-eye --timeout=180s
kubectl -n "$NS" rollout history deployment/digital-eye
echo
node=$(kubectl -n "$NS" get pods -l app.kubernetes.io/name=digital-eye -o jsonpath='{.items[*].spec.nodeName}' \
    | tr ' ' '\n' | sort | uniq -c | sort -rn | awk 'NR == 1 {print $2}')
echo "\$ kubectl drain $node --ignore-daemonsets --delete-emptydir-data   (the node with most digital-eye pods)"
kubectl drain "$node" --ignore-daemonsets --delete-emptydir-data --timeout=180s 2>&1 | cut -c1-160
kubectl -n "$NS" rollout status deployment/digital-eye --timeout=180s
kubectl -n "$NS" get pods,pdb -o wide | cut -c1-120
if kubectl -n "$NS" get pods -l app.kubernetes.io/name=digital-eye -o jsonpath='{.items[*].spec.nodeName}' | grep -qw "$node"; then
    fail "pods are still on the drained node $node"
fi
echo
log "PASS: dry-run, apply, rollout, rolling update and a PDB-guarded drain of $node on the loopback API server"
