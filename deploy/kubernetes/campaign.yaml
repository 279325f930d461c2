# A campaign as a Kubernetes Indexed Job: pod K (JOB_COMPLETION_INDEX = K) runs shard K/N into
# /data/shard-K on a shared volume; merge.yaml, applied once this Job has completed, joins them:
#
#   kubectl apply -f campaign.yaml
#   kubectl wait --for=condition=complete job/cayley-campaign --timeout=24h
#   kubectl apply -f merge.yaml
#
# The image must contain the `cayley` binary and the scenario file. A pod that is retried
# (backoffLimitPerIndex) resumes its shard instead of starting it again.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: cayley-campaign-data
spec:
  accessModes: ["ReadWriteMany"]
  resources:
    requests:
      storage: 10Gi
---
apiVersion: batch/v1
kind: Job
metadata:
  name: cayley-campaign
  labels: { stage: shards }
spec:
  completionMode: Indexed
  completions: 4          # N shards
  parallelism: 4
  backoffLimitPerIndex: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: cayley:latest
          resources:
            requests: { cpu: "2" }
          env:
            - name: SHARDS
              value: "4"  # keep equal to completions
            - name: SCENARIO
              value: /opt/cayley/scenarios/spacecraft-dispersed.toml
          command: ["/bin/sh", "-c"]
          args:
            - |
              set -e
              dir=/data/shard-$JOB_COMPLETION_INDEX
              resume=""
              [ -f "$dir/campaign.json" ] && resume=--resume
              exec cayley campaign "$SCENARIO" --shard "$JOB_COMPLETION_INDEX/$SHARDS" \
                --threads 2 --out "$dir" $resume
          volumeMounts:
            - { name: data, mountPath: /data }
      volumes:
        - name: data
          persistentVolumeClaim: { claimName: cayley-campaign-data }
