# The merge of valvetol-shards.yaml: apply once that Job has completed
#   kubectl wait --for=condition=complete job/valvetol-shards --timeout=24h
#   kubectl apply -f deploy/kubernetes/valvetol-merge.yaml
# It fails (exit 1) when a shard is missing or does not belong to the run, and (with
# --strict, exit 2) when a criterion does not pass; the run is in $OUT/merged either way.
apiVersion: batch/v1
kind: Job
metadata:
  name: valvetol-merge
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: valvetol:latest  # your image with the valvetol binary on PATH
          env:
            - name: SHARDS
              value: "16"
            - name: OUT
              value: /data/runs/train
          command: ["/bin/sh", "-c"]
          args:
            - |
              set -eu
              dirs=""
              i=1
              while [ "$i" -le "$SHARDS" ]; do dirs="$dirs $OUT/shard_$i"; i=$((i + 1)); done
              # $dirs is split on purpose: one argument per shard folder.
              exec valvetol merge $dirs --out "$OUT/merged" --force --strict
          resources:
            requests:
              cpu: "2"
              memory: 8Gi
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: valvetol-data
