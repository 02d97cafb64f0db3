# valvetol on Kubernetes: an Indexed Job runs one shard per pod (the pod's
# JOB_COMPLETION_INDEX is 0-based; the shard is index + 1 of SHARDS) on a shared volume.
# When it has completed, apply valvetol-merge.yaml. See deploy/README.md.
#
# Edit: the image, SHARDS (= completions), the study path on the volume, the claim,
# and resources (uncomment the GPU limit and use --backend gpu for GPU nodes).
apiVersion: batch/v1
kind: Job
metadata:
  name: valvetol-shards
spec:
  completionMode: Indexed
  completions: 16
  parallelism: 16
  backoffLimitPerIndex: 2
  maxFailedIndexes: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: valvetol:latest  # your image with the valvetol binary on PATH
          env:
            - name: SHARDS
              value: "16"
            - name: STUDY
              value: /data/studies/train.toml
            - name: OUT
              value: /data/runs/train
            - name: BACKEND
              value: cpu
          command: ["/bin/sh", "-c"]
          args:
            - |
              set -eu
              i=$((JOB_COMPLETION_INDEX + 1))
              dir="$OUT/shard_$i"
              if [ -f "$dir/shard.json" ]; then
                echo "shard $i/$SHARDS already finished"; exit 0
              fi
              # A retried pod resumes from the chunks its predecessor finished.
              exec valvetol run "$STUDY" --shard "$i/$SHARDS" --out "$dir" \
                --backend "$BACKEND" --quiet --resume
          resources:
            requests:
              cpu: "8"
              memory: 8Gi
            limits:
              memory: 16Gi
              # nvidia.com/gpu: 1
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: valvetol-data
