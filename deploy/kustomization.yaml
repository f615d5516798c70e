# kubectl apply -k deploy/
# The replicas (StatefulSet, Services, HPA, PDB) and the proxy (nginx Deployment), with
# the proxy's ConfigMap made from the same routing file the loopback test runs
# (nginx/grasp-force.conf) and the Kubernetes fleet file, and the template of the
# proxy's listen address.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - kubernetes/namespace.yaml
  - kubernetes/grasp-force.yaml
  - kubernetes/proxy.yaml
configMapGenerator:
  - name: grasp-force-proxy
    namespace: grasp-force
    files:
      - nginx/grasp-force.conf
      - kubernetes/fleet.conf
  # The address the proxy listens on, a template the nginx image fills in at start.
  - name: grasp-force-proxy-templates
    namespace: grasp-force
    files:
      - kubernetes/grasp-force-listen.conf.template
