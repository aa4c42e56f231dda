# A carvib parameter study as a Kubernetes Indexed Job (docs/studies.md): each of the
# `completions` pods runs one shard; carvib takes K from JOB_COMPLETION_INDEX (set by
# Kubernetes for Indexed Jobs) and N from CARVIB_SHARDS, which must equal `completions`.
# Every pod writes /study/out/shard-K-of-N.csv on a shared volume and skips samples already
# there, so a retried pod resumes its shard. When the Job has completed, merge the shards:
#
#   kubectl apply -f deploy/k8s/study-job.yaml
#   kubectl wait --for=condition=complete --timeout=24h job/carvib-study
#   kubectl apply -f deploy/k8s/study-collect-job.yaml     # carvib study collect
#
# Image: any image with the carvib binary and the scenes (e.g. built from this repository
# with `cargo build --release -p carvib-cli`); the study and scenes come from a ConfigMap
# or the image, the output from a ReadWriteMany volume.
apiVersion: batch/v1
kind: Job
metadata:
  name: carvib-study
spec:
  completionMode: Indexed
  completions: 8          # shards; keep CARVIB_SHARDS below equal
  parallelism: 8
  backoffLimitPerIndex: 2 # a failed shard is retried (and resumes), the others go on
  maxFailedIndexes: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: registry.example/carvib:latest
          command: ["carvib", "study", "/study/scenes/study_modes.toml", "--out", "/study/out"]
          env:
            - name: CARVIB_SHARDS
              value: "8"
          resources:
            requests: { cpu: "2", memory: "512Mi" }
            limits: { cpu: "2", memory: "1Gi" }
          volumeMounts:
            - { name: study, mountPath: /study }
      volumes:
        - name: study
          persistentVolumeClaim:
            claimName: carvib-study   # ReadWriteMany: every pod sees /study/out
