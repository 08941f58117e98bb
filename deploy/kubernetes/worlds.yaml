# commserver worlds on Kubernetes: an indexed Job with one world host per pod.
#
#   docker build -t commserver:0.1.0 .          # the repository's Dockerfile
#   kubectl apply -f deploy/kubernetes/worlds.yaml
#
# Pod i runs `commserver fleet` (the image's entrypoint), a world host with seed i, read
# from the Job's completion index, and is reachable as
# commserver-worlds-<i>.commserver-worlds:7100-7102 through the headless Service below.
# Its fleet runs one worker process per CPU the pod requests (COMMSERVER_PROCS from
# requests.cpu, rounded up); create_world places more worlds on those workers.  Scale the
# Job by changing completions and parallelism together, a pod by its cpu request.
# tests/deploy/test_kubernetes.py checks this file against the server and the Dockerfile;
# docs/scaling.md says how the fleet and this Job fit together.
apiVersion: v1
kind: Service
metadata:
  name: commserver-worlds
  labels:
    app.kubernetes.io/name: commserver
    app.kubernetes.io/component: world-host
spec:
  clusterIP: None  # headless: one DNS name per pod, no load balancing between worlds
  selector:
    app.kubernetes.io/name: commserver
    app.kubernetes.io/component: world-host
  ports:
    - name: robot
      port: 7100
      targetPort: robot
    - name: environment
      port: 7101
      targetPort: environment
    - name: control
      port: 7102
      targetPort: control
---
apiVersion: batch/v1
kind: Job
metadata:
  name: commserver-worlds
  labels:
    app.kubernetes.io/name: commserver
    app.kubernetes.io/component: world-host
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8  # every world runs at once: the robots of world i talk to pod i
  backoffLimit: 8
  activeDeadlineSeconds: 86400  # a world serves until deleted, or a day at most
  ttlSecondsAfterFinished: 3600
  template:
    metadata:
      labels:
        app.kubernetes.io/name: commserver
        app.kubernetes.io/component: world-host
    spec:
      subdomain: commserver-worlds  # the Service's name: pod DNS commserver-worlds-<i>.commserver-worlds
      restartPolicy: OnFailure  # the same index comes back with the same seed
      terminationGracePeriodSeconds: 15  # more than the fleet's stop wait (10 s, all workers at once)
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001  # the Dockerfile's commserver user
        runAsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: world
          image: commserver:0.1.0
          imagePullPolicy: IfNotPresent
          env:
            - name: COMMSERVER_SEED  # seed = the completion index (JOB_COMPLETION_INDEX)
              valueFrom:
                fieldRef:
                  fieldPath: metadata.annotations['batch.kubernetes.io/job-completion-index']
            # The control panel can cut every link: from the network it needs a token.
            # This one comes from the Secret `commserver` (key control-token); without that
            # Secret the server makes one up at each start and logs it once, as the event
            # control_token_generated (docs/security.md).  The liveness probe runs in the
            # pod, on loopback, where a made-up token is not needed.
            - name: COMMSERVER_CONTROL_TOKEN
              valueFrom:
                secretKeyRef:
                  name: commserver
                  key: control-token
                  optional: true
            - name: COMMSERVER_LOG_FORMAT
              value: json
            # One fleet worker per requested CPU.  Without a CPU limit the container has
            # no cgroup quota, and counting its CPUs would count the node's cores.
            - name: COMMSERVER_PROCS
              valueFrom:
                resourceFieldRef:
                  containerName: world
                  resource: requests.cpu  # divisor 1: rounded up to whole CPUs
          ports:
            - name: robot
              containerPort: 7100
            - name: environment
              containerPort: 7101
            - name: control
              containerPort: 7102
          readinessProbe:
            tcpSocket:
              port: robot
            periodSeconds: 5
          livenessProbe:  # a request answered, not just a socket accepted: a stuck loop fails it
            exec:
              command: ["commserver", "ctl", "get_system", "--port", "7102"]
            initialDelaySeconds: 5
            periodSeconds: 15
            timeoutSeconds: 5
          resources:
            requests:
              cpu: "2"  # two fleet workers (COMMSERVER_PROCS above)
              memory: 256Mi  # the front and two workers
            limits:
              memory: 512Mi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
