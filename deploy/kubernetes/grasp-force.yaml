# The replicas. A StatefulSet, not a Deployment: a job's requests must reach the pod
# that runs it, and the proxy finds that pod from the job id alone. Each pod's node id
# (--node-id) is its name (downward API), grasp-force-0, grasp-force-1, ...; a
# StatefulSet's pods, and only theirs, get a DNS name from it through the headless
# Service below: grasp-force-0.grasp-force-pods.grasp-force.svc.cluster.local. (A
# Deployment's pods have random names and no DNS name of their own: its template cannot
# set a hostname per pod.) podManagementPolicy Parallel starts and stops pods together:
# they share no state, so the ordered start of a StatefulSet buys nothing. Each pod
# keeps its jobs on a volume of its own (volumeClaimTemplates, --data-dir): a pod that
# restarts, or is rescheduled, finds its claim again under its name, and with it its
# jobs, which it replays before /readyz says 200.
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: grasp-force
  namespace: grasp-force
  labels: { app.kubernetes.io/name: grasp-force }
spec:
  serviceName: grasp-force-pods
  podManagementPolicy: Parallel
  replicas: 3
  selector:
    matchLabels: { app.kubernetes.io/name: grasp-force }
  template:
    metadata:
      labels: { app.kubernetes.io/name: grasp-force }
    spec:
      # Above the preStop pause (5 s) plus --shutdown-grace-secs (10 s) plus the exit.
      terminationGracePeriodSeconds: 30
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
      containers:
        - name: grasp-force
          image: grasp-force:0.1.0  # built from the Dockerfile; push it to your registry
          args:
            - --addr=0.0.0.0:8080
            - --probe-addr=0.0.0.0:8081
            - --shutdown-grace-secs=10
            - --log-format=json
          env:
            - name: GRASP_FORCE_NODE_ID
              valueFrom:
                fieldRef: { fieldPath: metadata.name }
            # The job store, on the pod's own volume (below).
            - name: GRASP_FORCE_DATA_DIR
              value: /var/lib/grasp-force
            # One worker per core the pod may use (the default counts the node's cores).
            - name: GRASP_FORCE_WORKERS
              valueFrom:
                resourceFieldRef: { resource: limits.cpu, divisor: "1" }
          ports:
            - { name: http, containerPort: 8080 }
            - { name: probes, containerPort: 8081 }
          # The probes on their own listener, which answers even when clients hold every
          # connection of the main one. /readyz is 503 while the pod drains: the pod
          # leaves the Services' endpoints, so new work goes elsewhere.
          readinessProbe:
            httpGet: { path: /readyz, port: probes }
            periodSeconds: 2
            failureThreshold: 1
          livenessProbe:
            httpGet: { path: /healthz, port: probes }
            periodSeconds: 10
            failureThreshold: 3
          lifecycle:
            # The endpoints controller and kube-proxy take a moment to drop a deleted
            # pod; it keeps serving (still accepting) until they have, then drains.
            preStop:
              sleep: { seconds: 5 }
          resources:
            # 2 cores: the machine the README's capacity notes were measured on. Memory:
            # the job memory budget (--job-memory-bytes, 4 GiB by default) bounds what
            # jobs hold; lower it with the limit (GRASP_FORCE_JOB_MEMORY_BYTES).
            requests: { cpu: "2", memory: 512Mi }
            limits: { cpu: "2", memory: 2Gi }
          volumeMounts:
            - { name: jobs, mountPath: /var/lib/grasp-force }
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities: { drop: [ALL] }
  # One volume per pod, kept across restarts and rescheduling (a StatefulSet keeps a
  # pod's claim when the pod goes, and gives it back to the pod of the same name). A
  # job takes a few kilobytes (BENCHMARKS.md, "Durable jobs"): 1 GiB holds far more
  # than the live and retained jobs a replica keeps.
  volumeClaimTemplates:
    - metadata:
        name: jobs
      spec:
        accessModes: [ReadWriteOnce]
        resources:
          requests: { storage: 1Gi }
---
# Each pod by name, for the proxy's job routes. Only ready pods are published: a
# draining, restarting or dead pod's name stops resolving, and the proxy answers its
# jobs 503 `replica-unavailable` with Retry-After (a restarting pod has them again once
# it is ready).
apiVersion: v1
kind: Service
metadata:
  name: grasp-force-pods
  namespace: grasp-force
spec:
  clusterIP: None
  publishNotReadyAddresses: false
  selector: { app.kubernetes.io/name: grasp-force }
  ports:
    - { name: http, port: 8080, targetPort: http }
---
# Every ready pod, for stateless work (solves, batches, new jobs, the viewer).
apiVersion: v1
kind: Service
metadata:
  name: grasp-force
  namespace: grasp-force
spec:
  selector: { app.kubernetes.io/name: grasp-force }
  ports:
    - { name: http, port: 8080, targetPort: http }
---
# More replicas when the CPU is busy: solver work is CPU-bound. A scale-down removes
# the highest ordinals; their jobs stay on their volumes and come back if the replica
# does (a scale-up to that ordinal again).
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: grasp-force
  namespace: grasp-force
spec:
  scaleTargetRef: { apiVersion: apps/v1, kind: StatefulSet, name: grasp-force }
  minReplicas: 3
  maxReplicas: 12
  metrics:
    - type: Resource
      resource:
        name: cpu
        target: { type: Utilization, averageUtilization: 70 }
  behavior:
    scaleDown:
      stabilizationWindowSeconds: 300
      policies:
        - { type: Pods, value: 1, periodSeconds: 60 }
---
# Voluntary disruptions (node drains, upgrades) take one replica at a time.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: grasp-force
  namespace: grasp-force
spec:
  maxUnavailable: 1
  selector:
    matchLabels: { app.kubernetes.io/name: grasp-force }
