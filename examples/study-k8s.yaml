# The accuracy study as a Kubernetes Indexed Job (one shard per completion
# index) and a merge Job, on a volume every pod mounts (ReadWriteMany):
#
#   kubectl create configmap ds402-robot --from-file=robot.toml=examples/robot.toml
#   kubectl apply -f examples/study-k8s.yaml
#   kubectl wait --for=condition=complete --timeout=2h job/ds402-study-merge
#   kubectl cp <a pod with the volume>:/results/merged ./accuracy-study
#
# Each pod runs `ds402-study --shard env/8`: the index comes from
# JOB_COMPLETION_INDEX, which an Indexed Job sets in every pod. The merge Job
# waits until all 8 manifests exist (a shard writes its manifest after its
# rows), then merges; ds402-study merge refuses shards that do not belong
# together. Image: any image with ds402 installed (cmake --install build/default
# --prefix /usr/local); set it in both Jobs. Keep completions, parallelism and
# the N of --shard env/N the same number, and start on an empty volume (the
# merge Job counts manifests: an earlier run's would start it too early).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: ds402-study-results
spec:
  accessModes: [ReadWriteMany]
  resources:
    requests:
      storage: 1Gi
---
apiVersion: batch/v1
kind: Job
metadata:
  name: ds402-study-shards
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  backoffLimit: 16          # retries over all indexes (or backoffLimitPerIndex on Kubernetes >= 1.29)
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: ds402:0.2.0
          command: ["/bin/sh", "-c"]
          args:
            - >-
              exec ds402-study --config /config/robot.toml --shard env/8
              --out /results/shard-$JOB_COMPLETION_INDEX
          resources:
            requests: {cpu: "2"}
            limits: {cpu: "2"}
          volumeMounts:
            - {name: results, mountPath: /results}
            - {name: config, mountPath: /config}
      volumes:
        - name: results
          persistentVolumeClaim: {claimName: ds402-study-results}
        - name: config
          configMap: {name: ds402-robot}
---
apiVersion: batch/v1
kind: Job
metadata:
  name: ds402-study-merge
spec:
  backoffLimit: 0
  activeDeadlineSeconds: 7200   # a shard that never finishes fails the merge instead of hanging it
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: ds402:0.2.0
          command: ["/bin/sh", "-c"]
          args:
            - >-
              until [ "$(ls /results/shard-*/manifest.json 2>/dev/null | wc -l)" -ge 8 ]; do sleep 15; done;
              exec ds402-study merge /results/shard-*/ --out /results/merged
          volumeMounts:
            - {name: results, mountPath: /results}
      volumes:
        - name: results
          persistentVolumeClaim: {claimName: ds402-study-results}
