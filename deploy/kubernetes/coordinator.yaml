# The coordinator: one pod (replicas 1, strategy Recreate: the old pod is gone before the new
# one mounts the checkpoint volume, so two coordinators never share it) and its Service.
# SIGTERM (pod deletion, eviction, a node drain) makes it write its checkpoint and exit 143;
# the next pod resumes from /checkpoint, and `submit` clients that keep their --client-id
# get their jobs back (deploy/kubernetes/README.md).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: lumenfarm-coordinator
  namespace: lumenfarm
  labels:
    app.kubernetes.io/name: lumenfarm-coordinator
    app.kubernetes.io/part-of: lumenfarm
spec:
  replicas: 1
  strategy:
    type: Recreate
  selector:
    matchLabels:
      app.kubernetes.io/name: lumenfarm-coordinator
  template:
    metadata:
      labels:
        app.kubernetes.io/name: lumenfarm-coordinator
        app.kubernetes.io/part-of: lumenfarm
    spec:
      terminationGracePeriodSeconds: 60
      securityContext:
        runAsNonRoot: true
        runAsUser: 65532
        runAsGroup: 65532
        fsGroup: 65532
      containers:
        - name: coordinator
          image: lumenfarm:0.1.0
          command: ["lumenfarm"]
          args:
            - coordinator
            - --bind
            - tcp://0.0.0.0:5555
            - --public
            - --curve-keys
            - /keys
            - --checkpoint
            - /checkpoint
            - --checkpoint-s
            - "10"
          ports:
            - name: zmq
              containerPort: 5555
              protocol: TCP
          readinessProbe:
            tcpSocket:
              port: zmq
            periodSeconds: 10
          resources:
            requests:
              cpu: "1"
              memory: 2Gi
            limits:
              memory: 4Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: keys
              mountPath: /keys
              readOnly: true
            - name: checkpoint
              mountPath: /checkpoint
      volumes:
        # /keys/coordinator.key and .pub, and the admitted clients in /keys/authorized/.
        - name: keys
          projected:
            defaultMode: 0400
            sources:
              - secret:
                  name: lumenfarm-coordinator-key
                  items:
                    - key: coordinator.key
                      path: coordinator.key
                    - key: coordinator.pub
                      path: coordinator.pub
              - secret:
                  name: lumenfarm-client-key
                  items:
                    - key: client.pub
                      path: authorized/client.pub
        - name: checkpoint
          persistentVolumeClaim:
            claimName: lumenfarm-checkpoint
---
apiVersion: v1
kind: Service
metadata:
  name: lumenfarm-coordinator
  namespace: lumenfarm
  labels:
    app.kubernetes.io/name: lumenfarm-coordinator
    app.kubernetes.io/part-of: lumenfarm
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: lumenfarm-coordinator
  ports:
    - name: zmq
      port: 5555
      targetPort: zmq
      protocol: TCP
