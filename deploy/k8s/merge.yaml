# The merge step of bake-transfer.yaml: joins /bakes/bunny00/shard_*.prt into merged.prt.
# Apply after `kubectl wait --for=condition=complete job/prt-bake-transfer`.
apiVersion: batch/v1
kind: Job
metadata:
  name: prt-merge-transfer
spec:
  completions: 1
  backoffLimit: 0                  # a refused merge (missing or mismatched shard) will not fix itself
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: registry.example.invalid/prt:0.1.0
          command: ["/bin/sh", "-c"]
          args:
            - exec prt merge /bakes/bunny00/shard_*.prt --out /bakes/bunny00/merged.prt && prt inspect /bakes/bunny00/merged.prt
          resources:
            requests: {cpu: "1", memory: 1Gi}
          volumeMounts:
            - {name: bakes, mountPath: /bakes}
      volumes:
        - name: bakes
          persistentVolumeClaim: {claimName: prt-bakes}
