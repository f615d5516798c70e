# The proxy: nginx as a Deployment of its own (stateless: any proxy pod routes any
# request), with deploy/nginx/grasp-force.conf and fleet.conf (this directory) in a
# ConfigMap that deploy/kustomization.yaml makes from those files.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: grasp-force-proxy
  namespace: grasp-force
  labels: { app.kubernetes.io/name: grasp-force-proxy }
spec:
  replicas: 2
  selector:
    matchLabels: { app.kubernetes.io/name: grasp-force-proxy }
  template:
    metadata:
      labels: { app.kubernetes.io/name: grasp-force-proxy }
    spec:
      # Open event streams get this long to end when a proxy pod stops (nginx's
      # graceful quit waits for them).
      terminationGracePeriodSeconds: 60
      containers:
        - name: nginx
          image: nginx:1.27
          ports:
            - { name: http, containerPort: 8080 }
          readinessProbe:
            tcpSocket: { port: http }
            periodSeconds: 5
          livenessProbe:
            tcpSocket: { port: http }
            periodSeconds: 10
          lifecycle:
            preStop:
              sleep: { seconds: 5 }
          resources:
            requests: { cpu: 250m, memory: 64Mi }
            limits: { cpu: "1", memory: 256Mi }
          volumeMounts:
            - { name: config, mountPath: /etc/nginx/conf.d }
      volumes:
        - name: config
          configMap: { name: grasp-force-proxy }
---
apiVersion: v1
kind: Service
metadata:
  name: grasp-force-proxy
  namespace: grasp-force
spec:
  type: LoadBalancer
  selector: { app.kubernetes.io/name: grasp-force-proxy }
  ports:
    - { name: http, port: 80, targetPort: http }
---
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: grasp-force-proxy
  namespace: grasp-force
spec:
  minAvailable: 1
  selector:
    matchLabels: { app.kubernetes.io/name: grasp-force-proxy }
