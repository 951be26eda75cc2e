# Sharded `prt bake transfer` as a Kubernetes Indexed Job, then a merge Job.
# Not run by the test suite; see README.md. Apply the bake, wait for it, then the merge:
#   kubectl apply -f bake-transfer.yaml   (creates the PVC and the bake Job)
#   kubectl wait --for=condition=complete job/prt-bake-transfer --timeout=2h
#   kubectl apply -f merge.yaml
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: prt-bakes
spec:
  accessModes: ["ReadWriteMany"]   # every pod writes its shard to the same volume
  resources:
    requests:
      storage: 10Gi
---
apiVersion: batch/v1
kind: Job
metadata:
  name: prt-bake-transfer
spec:
  completionMode: Indexed          # pod i gets JOB_COMPLETION_INDEX=i
  completions: 4                   # N shards
  parallelism: 4
  backoffLimitPerIndex: 2          # retry a failed shard alone (Kubernetes >= 1.29)
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: bake
          image: registry.example.invalid/prt:0.1.0   # an image with /usr/local/bin/prt
          env:
            - name: N_SHARDS
              value: "4"                               # keep equal to .spec.completions
            - name: RAYON_NUM_THREADS
              value: "2"                               # keep equal to the CPU request
          command: ["/bin/sh", "-c"]
          args:
            - >-
              exec prt bake transfer
              --mesh /data/meshes/bunny00.off
              --bands 4 --samples 256 --kind shadowed --seed 0
              --shard "${JOB_COMPLETION_INDEX}/${N_SHARDS}"
              --out "/bakes/bunny00/shard_${JOB_COMPLETION_INDEX}.prt"
          resources:
            requests: {cpu: "2", memory: 1Gi}
            limits: {cpu: "2", memory: 2Gi}
          volumeMounts:
            - {name: bakes, mountPath: /bakes}
            - {name: data, mountPath: /data, readOnly: true}
      initContainers:
        - name: mkdir
          image: busybox:1.36
          command: ["mkdir", "-p", "/bakes/bunny00"]
          volumeMounts:
            - {name: bakes, mountPath: /bakes}
      volumes:
        - name: bakes
          persistentVolumeClaim: {claimName: prt-bakes}
        - name: data
          persistentVolumeClaim: {claimName: prt-data, readOnly: true}   # holds meshes/
