# The farm's volumes (deploy/kubernetes/README.md, "Storage"):
#   lumenfarm-checkpoint: the coordinator's --checkpoint folder; it outlives the pod, so a
#     rescheduled or evicted coordinator resumes its unfinished jobs bit for bit.
#   lumenfarm-scenes: scenes and their meshes and textures, read by the workers and by
#     `submit` at the same path (/scenes) in every pod: a ReadWriteMany class (NFS, CephFS).
#   lumenfarm-output: where the example render Job writes its image.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: lumenfarm-checkpoint
  namespace: lumenfarm
  labels:
    app.kubernetes.io/part-of: lumenfarm
spec:
  accessModes: ["ReadWriteOnce"]
  resources:
    requests:
      storage: 10Gi
---
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: lumenfarm-scenes
  namespace: lumenfarm
  labels:
    app.kubernetes.io/part-of: lumenfarm
spec:
  accessModes: ["ReadWriteMany"]
  resources:
    requests:
      storage: 50Gi
---
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: lumenfarm-output
  namespace: lumenfarm
  labels:
    app.kubernetes.io/part-of: lumenfarm
spec:
  accessModes: ["ReadWriteOnce"]
  resources:
    requests:
      storage: 10Gi
