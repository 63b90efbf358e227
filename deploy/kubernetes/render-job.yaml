# An example render: a Job that submits one scene to the coordinator and writes the image
# to the lumenfarm-output volume. Its --client-id is fixed, so a retried pod (or a
# coordinator that restarted from its checkpoint) hands this Job its job back instead of
# rendering it again. Copy it per render: change metadata.name, --client-id, the scene,
# --out and the render flags (`lumenfarm --help`, "submit").
apiVersion: batch/v1
kind: Job
metadata:
  name: lumenfarm-render-cornell-box
  namespace: lumenfarm
  labels:
    app.kubernetes.io/name: lumenfarm-render
    app.kubernetes.io/part-of: lumenfarm
spec:
  backoffLimit: 3
  ttlSecondsAfterFinished: 86400
  template:
    metadata:
      labels:
        app.kubernetes.io/name: lumenfarm-render
        app.kubernetes.io/part-of: lumenfarm
    spec:
      restartPolicy: OnFailure
      securityContext:
        runAsNonRoot: true
        runAsUser: 65532
        runAsGroup: 65532
        fsGroup: 65532
      containers:
        - name: submit
          image: lumenfarm:0.1.0
          command: ["lumenfarm"]
          args:
            - submit
            - --coordinator
            - tcp://lumenfarm-coordinator:5555
            - --curve-keys
            - /keys
            - --client-id
            - render-cornell-box
            - /scenes/cornell-box/scene.json
            - --iterations
            - "1024"
            - --out
            - /output/cornell-box.exr
            - --wait-s
            - "600"
          resources:
            requests:
              cpu: 100m
              memory: 512Mi
            limits:
              memory: 1Gi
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
            - name: output
              mountPath: /output
      volumes:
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
        - name: output
          persistentVolumeClaim:
            claimName: lumenfarm-output
