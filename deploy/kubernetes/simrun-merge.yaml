# The merge step of deploy/kubernetes/simrun-table6-ours.yaml: joins the 16 shard files into
# /results/ours.json, the file one machine would have written (apart from `perf`). It refuses, naming
# the files or flight indices, when a shard is missing, duplicated, incomplete or of another run.
apiVersion: batch/v1
kind: Job
metadata:
  name: simrun-ours-merge
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: simrun:latest
          command: ["/bin/sh", "-c"]
          args:
            - simrun merge /results/ours.shards/shard-*.json --out /results/ours.json
          volumeMounts:
            - name: results
              mountPath: /results
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: simrun-results
