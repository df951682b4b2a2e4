# A needle-twin study on Kubernetes (deploy/README.md): an Indexed Job of N
# shards writing to a shared volume, then a Job that merges them.
#   kubectl apply -f deploy/k8s/study-job.yaml        # the shards
#   kubectl wait --for=condition=complete job/needle-twin-shards --timeout=24h
#   kubectl apply -f deploy/k8s/merge-job.yaml        # the merge
# The image holds the needle-twin binary and the study's files under /study;
# the volume `results` is a ReadWriteMany claim every pod mounts at /results.
# Kubernetes numbers completions 0..N-1; the twin's shards are 1..N.
apiVersion: batch/v1
kind: Job
metadata:
  name: needle-twin-shards
spec:
  completionMode: Indexed
  completions: 100          # N: the study's shards
  parallelism: 100
  backoffLimitPerIndex: 2
  # A pod evicted or preempted (its node drained, a spot node reclaimed) is
  # retried without counting against backoffLimitPerIndex: its shard
  # resumes from its journal on the volume, losing only the point in progress.
  podFailurePolicy:
    rules:
      - action: Ignore
        onPodConditions:
          - type: DisruptionTarget
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: needle-twin:latest
          resources:
            requests: { cpu: "2", memory: 1Gi }
          env:
            - name: SHARDS
              value: "100"   # keep equal to completions
            - name: RAYON_NUM_THREADS
              value: "2"
          command: ["/bin/sh", "-c"]
          args:
            - exec needle-twin sweep /study/deploy/study-1000.toml
              --shard "$((JOB_COMPLETION_INDEX + 1))/$SHARDS" --out /results
          volumeMounts:
            - { name: results, mountPath: /results }
      volumes:
        - name: results
          persistentVolumeClaim: { claimName: needle-twin-results }
