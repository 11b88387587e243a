# kubectl apply -k deploy/k8s   (after creating the avdrl-curve Secret: see make_secret.sh)
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: avdrl
resources:
  - namespace.yaml
  - configmap.yaml
  - learner.yaml
  - actors.yaml
# The image built by deploy/k8s/Dockerfile, pushed to your registry:
images:
  - name: avdrl
    newName: avdrl          # e.g. registry.example.com/avdrl
    newTag: latest
