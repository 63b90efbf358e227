# The workers: one pod per CPU socket of the nodes that render (replicas = the sockets you
# give the farm). Each pod is Guaranteed QoS with whole CPUs (requests = limits, an integer
# cpu count = the cores of one socket), so a kubelet with the static CPU manager policy
# gives it those cores exclusively, and the single-numa-node topology manager policy puts
# them (and its memory) on one NUMA node (deploy/kubernetes/README.md, "Nodes"). The worker
# binds to the CPU set it is given (sched_getaffinity; by default the first NUMA node's
# allowed cores, here all of them). Set cpu to your socket's core count, memory to what a
# job needs, and --memory-budget-mib a little under the memory limit, so a job that needs
# more is refused rather than OOM-killed.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: lumenfarm-worker
  namespace: lumenfarm
  labels:
    app.kubernetes.io/name: lumenfarm-worker
    app.kubernetes.io/part-of: lumenfarm
spec:
  replicas: 4
  selector:
    matchLabels:
      app.kubernetes.io/name: lumenfarm-worker
  template:
    metadata:
      labels:
        app.kubernetes.io/name: lumenfarm-worker
        app.kubernetes.io/part-of: lumenfarm
    spec:
      # SIGTERM: the worker finishes its iteration in hand and flushes (--stop-s).
      terminationGracePeriodSeconds: 30
      securityContext:
        runAsNonRoot: true
        runAsUser: 65532
        runAsGroup: 65532
      containers:
        - name: worker
          image: lumenfarm:0.1.0
          command: ["lumenfarm"]
          args:
            - worker
            - --connect
            - tcp://lumenfarm-coordinator:5555
            - --curve-keys
            - /keys
            - --name
            - $(POD_NAME)
            - --memory-budget-mib
            - "30720"
            - --stop-s
            - "20"
          env:
            - name: POD_NAME
              valueFrom:
                fieldRef:
                  fieldPath: metadata.name
          resources:
            # Guaranteed QoS: requests = limits for cpu and memory, cpu a whole number.
            requests:
              cpu: "16"
              memory: 32Gi
            limits:
              cpu: "16"
              memory: 32Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: keys
              mountPath: /keys
              readOnly: true
            - name: scenes
              mountPath: /scenes
              readOnly: true
      volumes:
        # /keys/coordinator.pub (whom to trust) and the client pair (who we are).
        - name: keys
          projected:
            defaultMode: 0400
            sources:
              - secret:
                  name: lumenfarm-coordinator-key
                  items:
                    - key: coordinator.pub
                      path: coordinator.pub
              - secret:
                  name: lumenfarm-client-key
                  items:
                    - key: client.key
                      path: client.key
                    - key: client.pub
                      path: client.pub
        - name: scenes
          persistentVolumeClaim:
            claimName: lumenfarm-scenes
            readOnly: true
