# The merge step of deploy/kubernetes/simrun-table6-ours.yaml: joins the 16 shard files into
# /results/ours.json, the file one machine would have written (apart from `perf`). It first lists what
# is missing (`simrun merge --missing`: a shard whose pods spent backoffLimitPerIndex, with the flights
# its journal holds) and fails then; `kubectl delete job simrun-ours-shards` and applying the shards
# again continues those shards from their journals. The merge refuses, naming the files or flight
# indices, when a shard is duplicated or of another run.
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
          command: ["/bin/bash", "-c"]
          args:
            - >-
              simrun merge --missing /results/ours.shards/shard-{0..15}.json &&
              simrun merge /results/ours.shards/shard-*.json --out /results/ours.json
          volumeMounts:
            - name: results
              mountPath: /results
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: simrun-results
