# The actors: stateless, so a Deployment; scale with
#   kubectl -n avdrl scale deployment/avdrl-actor --replicas=N
# (keep replicas x --envs <= train.num_envs of the ConfigMap; extra actors wait for a free slot).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: avdrl-actor
  namespace: avdrl
  labels:
    app.kubernetes.io/name: avdrl
    app.kubernetes.io/component: actor
spec:
  replicas: 8
  selector:
    matchLabels:
      app.kubernetes.io/name: avdrl
      app.kubernetes.io/component: actor
  template:
    metadata:
      labels:
        app.kubernetes.io/name: avdrl
        app.kubernetes.io/component: actor
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9101"
        prometheus.io/path: /metrics
    spec:
      terminationGracePeriodSeconds: 15
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
      containers:
        - name: actor
          image: avdrl:latest
          imagePullPolicy: IfNotPresent
          # args only: the image's entrypoint (tini) stays PID 1 and forwards SIGTERM.
          args:
            - avdrl-actor
            - --learner=tcp://avdrl-learner-0.avdrl-learner:5557
            - --envs=2
            - --threads=2
            - --curve-secret-key=/etc/avdrl/keys/actor.key
            - --curve-server-key=/etc/avdrl/keys/learner.pub
            - --metrics-bind=0.0.0.0:9101
          ports:
            - name: metrics
              containerPort: 9101
          # Alive while the process serves; ready once registered with the learner.
          livenessProbe:
            httpGet:
              path: /healthz
              port: metrics
            periodSeconds: 20
          readinessProbe:
            httpGet:
              path: /readyz
              port: metrics
            periodSeconds: 10
          resources:
            requests:
              cpu: "2"
              memory: 512Mi
            limits:
              memory: 1Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
          volumeMounts:
            - name: actor-key
              mountPath: /etc/avdrl/keys
              readOnly: true
      volumes:
        - name: actor-key
          secret:
            secretName: avdrl-curve
            defaultMode: 0440
            items:
              - key: actor.key
                path: actor.key
              - key: learner.pub
                path: learner.pub
