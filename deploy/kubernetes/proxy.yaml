# The proxy: nginx as a Deployment of its own (stateless: any proxy pod routes any
# request), with deploy/nginx/grasp-force.conf and fleet.conf (this directory) in a
# ConfigMap that deploy/kustomization.yaml makes from those files, and the address it
# listens on (grasp-force-listen.conf.template) in another, of templates.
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
          # Listen on the pod's address only (deploy/kubernetes/grasp-force-listen.conf.template):
          # the image's entrypoint substitutes POD_IP, and nothing else (nginx's own
          # $variables stay), into /etc/nginx/grasp-force-listen.conf.
          env:
            - name: POD_IP
              valueFrom:
                fieldRef: { fieldPath: status.podIP }
            - { name: NGINX_ENVSUBST_FILTER, value: ^POD_IP$ }
            - { name: NGINX_ENVSUBST_OUTPUT_DIR, value: /etc/nginx }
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
            - { name: templates, mountPath: /etc/nginx/templates }
      volumes:
        - name: config
          configMap: { name: grasp-force-proxy }
        - name: templates
          configMap: { name: grasp-force-proxy-templates }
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
