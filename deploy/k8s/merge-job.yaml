# The merge of deploy/k8s/study-job.yaml's shards into the unsharded tables
# (/results/merged/study-1000.targets.parquet and .points.parquet).
apiVersion: batch/v1
kind: Job
metadata:
  name: needle-twin-merge
spec:
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: needle-twin:latest
          command: ["/bin/sh", "-c"]
          args:
            - exec needle-twin merge /results/study-1000.shard-*-of-100.targets.parquet
              --out /results/merged
          volumeMounts:
            - { name: results, mountPath: /results }
      volumes:
        - name: results
          persistentVolumeClaim: { claimName: needle-twin-results }
