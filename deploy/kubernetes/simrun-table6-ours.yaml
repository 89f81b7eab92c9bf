# A simrun run as a Kubernetes Indexed Job: one pod per shard, then a merge Job.
#
# Not tested here (no cluster is reachable from the development machine); the shard and merge
# commands are the ones `.ci/run` tests on a real Slurm cluster. Adapt before use:
#   - `image`: an image with the simrun binary on PATH and the repository's results/models (for the
#     learned methods' weights) at /simrun; build it from a release build of this workspace.
#   - the PersistentVolumeClaim `simrun-results`: ReadWriteMany storage every pod mounts at /results.
#   - `completions`/`parallelism` and the `N` in `--shard`: the shard count, the same in both places.
#
#   kubectl apply -f deploy/kubernetes/simrun-table6-ours.yaml      # the shards
#   kubectl wait --for=condition=complete job/simrun-ours-shards --timeout=24h
#   kubectl apply -f deploy/kubernetes/simrun-merge.yaml            # the merge (see that file)
#
# A pod that fails is retried for its index alone (backoffLimitPerIndex) and continues from its
# shard's journal on the shared volume (`--resume`: only the flights that were in the air fly again);
# a pod lost to its node being drained or preempted (DisruptionTarget) is retried without counting
# against that limit. `kubectl get pods -l job-name=simrun-ours-shards` shows which index failed,
# and `simrun merge --missing` (the merge Job's first step) what each unfinished shard holds.
apiVersion: batch/v1
kind: Job
metadata:
  name: simrun-ours-shards
spec:
  completionMode: Indexed
  completions: 16
  parallelism: 16
  backoffLimitPerIndex: 3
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
          image: simrun:latest
          workingDir: /simrun
          resources:
            requests:
              cpu: "2"
              memory: 2Gi
          command: ["/bin/sh", "-c"]
          args:
            - >-
              simrun run --map all --method ours
              --shard "${JOB_COMPLETION_INDEX}/16" --threads 2
              --out "/results/ours.shards/shard-${JOB_COMPLETION_INDEX}.json" --resume -q
          volumeMounts:
            - name: results
              mountPath: /results
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: simrun-results
