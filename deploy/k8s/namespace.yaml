apiVersion: v1
kind: Namespace
metadata:
  name: avdrl
  labels:
    app.kubernetes.io/part-of: avdrl
