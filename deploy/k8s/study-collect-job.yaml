# Merges the shards of deploy/k8s/study-job.yaml once that Job has completed
# (`carvib study collect`: results.csv, summary, sensitivity, plots in /study/out).
apiVersion: batch/v1
kind: Job
metadata:
  name: carvib-study-collect
spec:
  backoffLimit: 1
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: collect
          image: registry.example/carvib:latest
          command: ["carvib", "study", "collect", "/study/out"]
          volumeMounts:
            - { name: study, mountPath: /study }
      volumes:
        - name: study
          persistentVolumeClaim:
            claimName: carvib-study
