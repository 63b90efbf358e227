# The namespace every lumenfarm object lives in (deploy/kubernetes/README.md).
apiVersion: v1
kind: Namespace
metadata:
  name: lumenfarm
  labels:
    app.kubernetes.io/part-of: lumenfarm
