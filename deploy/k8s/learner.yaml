# The learner: a one-replica StatefulSet (stable name avdrl-learner-0 and its own volume for the run
# dir), a headless Service (DNS avdrl-learner-0.avdrl-learner.avdrl.svc.cluster.local), and a
# PodDisruptionBudget. The evaluator runs beside it in the same pod and follows it through the
# loopback control endpoint, writing its reports into the same volume (run/ and eval/).
apiVersion: v1
kind: Service
metadata:
  name: avdrl-learner
  namespace: avdrl
  labels:
    app.kubernetes.io/name: avdrl
    app.kubernetes.io/component: learner
spec:
  clusterIP: None
  selector:
    app.kubernetes.io/name: avdrl
    app.kubernetes.io/component: learner
  ports:
    - name: trajectory
      port: 5555
      targetPort: trajectory
    - name: weights
      port: 5556
      targetPort: weights
    - name: control
      port: 5557
      targetPort: control
    - name: metrics
      port: 9100
      targetPort: metrics
---
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: avdrl-learner
  namespace: avdrl
  labels:
    app.kubernetes.io/name: avdrl
    app.kubernetes.io/component: learner
spec:
  serviceName: avdrl-learner
  replicas: 1
  podManagementPolicy: OrderedReady
  selector:
    matchLabels:
      app.kubernetes.io/name: avdrl
      app.kubernetes.io/component: learner
  template:
    metadata:
      labels:
        app.kubernetes.io/name: avdrl
        app.kubernetes.io/component: learner
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9100"
        prometheus.io/path: /metrics
    spec:
      # SIGTERM: the learner finishes the update in progress and writes a final checkpoint.
      terminationGracePeriodSeconds: 120
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
      # nodeSelector: {avdrl/role: learner}   # pin it to the node class you want
      containers:
        - name: learner
          image: avdrl:latest
          imagePullPolicy: IfNotPresent
          # args only: the image's entrypoint (tini) stays PID 1 and forwards SIGTERM.
          args:
            - avdrl-learner
            - --config=/etc/avdrl/config/run.pbtxt
            - --run-dir=/var/lib/avdrl/run
            - --auto-resume
            - --curve-secret-key=/etc/avdrl/keys/learner.key
            - --curve-allow=/etc/avdrl/allow
          ports:
            - name: trajectory
              containerPort: 5555
            - name: weights
              containerPort: 5556
            - name: control
              containerPort: 5557
            - name: metrics
              containerPort: 9100
          livenessProbe:
            httpGet:
              path: /healthz
              port: metrics
            initialDelaySeconds: 10
            periodSeconds: 20
            timeoutSeconds: 5
            failureThreshold: 3
          readinessProbe:
            httpGet:
              path: /readyz
              port: metrics
            periodSeconds: 5
            timeoutSeconds: 3
          resources:
            requests:
              cpu: "4"
              memory: 4Gi
            limits:
              memory: 8Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
          volumeMounts:
            - name: run
              mountPath: /var/lib/avdrl
            - name: config
              mountPath: /etc/avdrl/config
              readOnly: true
            - name: learner-key
              mountPath: /etc/avdrl/keys
              readOnly: true
            - name: allow
              mountPath: /etc/avdrl/allow
              readOnly: true
            - name: tmp
              mountPath: /tmp
        - name: evaluator
          image: avdrl:latest
          imagePullPolicy: IfNotPresent
          # args only: the image's entrypoint (tini) stays PID 1 and forwards SIGTERM.
          args:
            - avdrl-evaluator
            - run
            - --follow=tcp://127.0.0.1:5558
            - --out=/var/lib/avdrl/eval
            - --episodes=20
            - --poll-s=60
            - --keep-following
            - --quiet
          resources:
            requests:
              cpu: "1"
              memory: 1Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
          volumeMounts:
            - name: run
              mountPath: /var/lib/avdrl
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: config
          configMap:
            name: avdrl-config
        - name: learner-key
          secret:
            secretName: avdrl-curve
            defaultMode: 0440
            items:
              - key: learner.key
                path: learner.key
        - name: allow
          secret:
            secretName: avdrl-curve
            defaultMode: 0440
            items:
              - key: actor.pub
                path: actor.pub
        - name: tmp
          emptyDir: {}
  volumeClaimTemplates:
    - metadata:
        name: run
      spec:
        accessModes: ["ReadWriteOnce"]
        resources:
          requests:
            storage: 10Gi
---
# Voluntary disruptions (node drains) would interrupt training: they must wait for an operator.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: avdrl-learner
  namespace: avdrl
spec:
  maxUnavailable: 0
  selector:
    matchLabels:
      app.kubernetes.io/name: avdrl
      app.kubernetes.io/component: learner
