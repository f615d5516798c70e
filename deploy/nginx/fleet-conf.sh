#!/usr/bin/env bash
# Prints the fleet file that deploy/nginx/grasp-force.conf includes for a fixed set of
# replicas: the balanced upstream `grasp_force` over all of them, one upstream per
# replica, and the map from node id to it.
#
#   deploy/nginx/fleet-conf.sh a=127.0.0.1:8081 b=127.0.0.1:8082 c=127.0.0.1:8083 > fleet.conf
#
# Each argument is NODE_ID=HOST:PORT, the replica's --node-id and --addr.
# (fleet.conf.example is this script's output for those three, with its comments.)
set -euo pipefail
[ $# -gt 0 ] || { echo "usage: $0 NODE_ID=HOST:PORT..." >&2; exit 2; }
for replica in "$@"; do
  node=${replica%%=*} addr=${replica#*=}
  [[ $node =~ ^[a-z0-9]([a-z0-9-]{0,61}[a-z0-9])?$ ]] || { echo "not a node id: $node" >&2; exit 2; }
  [[ $addr =~ ^[A-Za-z0-9.:-]+:[0-9]+$ ]] || { echo "not HOST:PORT: $addr" >&2; exit 2; }
done
# A replica counts as failed after max_fails failures (a refused or broken connection,
# a 503) and gets no requests for fail_timeout; then one request tries it again. The
# request that failed is retried on another replica (proxy_next_upstream). keepalive_timeout
# stays below the replicas' idle keep-alive (--header-read-timeout-ms, 10 s), so nginx
# never reuses a connection a replica is closing.
echo "upstream grasp_force {"
echo "    least_conn;"
for replica in "$@"; do
  echo "    server ${replica#*=} max_fails=1 fail_timeout=2s;"
done
echo "    keepalive 32;"
echo "    keepalive_timeout 5s;"
echo "}"
for replica in "$@"; do
  echo "upstream grasp_force_${replica%%=*} {"
  echo "    server ${replica#*=};"
  echo "    keepalive 8;"
  echo "    keepalive_timeout 5s;"
  echo "}"
done
echo 'map $grasp_node $grasp_replica {'
echo '    default "";'
for replica in "$@"; do
  echo "    ${replica%%=*} grasp_force_${replica%%=*};"
done
echo "}"
