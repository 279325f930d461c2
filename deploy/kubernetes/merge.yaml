# Joins the shards of campaign.yaml (apply after that Job completed; see there).
apiVersion: batch/v1
kind: Job
metadata:
  name: cayley-campaign-merge
  labels: { stage: merge }
spec:
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: cayley:latest
          command: ["/bin/sh", "-c"]
          args:
            - exec cayley merge /data/shard-0 /data/shard-1 /data/shard-2 /data/shard-3 --out /data/merged
          volumeMounts:
            - { name: data, mountPath: /data }
      volumes:
        - name: data
          persistentVolumeClaim: { claimName: cayley-campaign-data }
