apiVersion: apps/v1
kind: Deployment
metadata:
  name: digital-eye
  labels:
    app.kubernetes.io/name: digital-eye
    app.kubernetes.io/component: api
spec:
  replicas: 2
  revisionHistoryLimit: 5
  selector:
    matchLabels:
      app.kubernetes.io/name: digital-eye
      app.kubernetes.io/component: api
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxSurge: 1
      maxUnavailable: 0        # a new pod is ready before an old one goes
  template:
    metadata:
      labels:
        app.kubernetes.io/name: digital-eye
        app.kubernetes.io/component: api
    spec:
      automountServiceAccountToken: false
      enableServiceLinks: false
      # preStop pause (5 s) + graceful drain (--graceful-timeout 20 s) + margin
      terminationGracePeriodSeconds: 30
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      topologySpreadConstraints:
        - maxSkew: 1
          topologyKey: kubernetes.io/hostname
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels:
              app.kubernetes.io/name: digital-eye
              app.kubernetes.io/component: api
      containers:
        - name: api
          image: digital-eye
          imagePullPolicy: IfNotPresent
          # one uvicorn worker per pod; on SIGTERM /readyz turns 503 at once, then the
          # requests in flight get up to 20 s (docs/deploy.md, "Graceful life cycle")
          command: ["digital-eye", "serve", "--workers", "1", "--graceful-timeout", "20"]
          envFrom:
            - configMapRef:
                name: digital-eye
          env:
            - name: DIGITAL_EYE_API_KEY
              valueFrom:
                secretKeyRef:
                  name: digital-eye-api-key
                  key: api-key
                  optional: true
          ports:
            - name: http
              containerPort: 8000
              protocol: TCP
          # a CPU request (what the HPA and the scheduler count), a memory limit, no CPU
          # limit (throttling a search only makes it late)
          # (the CPU request = DIGITAL_EYE_THREADS of the ConfigMap: one search per core)
          resources:
            requests:
              cpu: "2"
              memory: 512Mi
            limits:
              memory: 1Gi
          startupProbe:        # the model loads and self-tests before the port opens
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 2
            timeoutSeconds: 2
            failureThreshold: 60
          readinessProbe:      # 503 while starting and from the first moment of SIGTERM
            httpGet:
              path: /readyz
              port: http
            periodSeconds: 5
            timeoutSeconds: 2
            failureThreshold: 1
            successThreshold: 1
          livenessProbe:       # the event loop answers (CPU work runs on threads)
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          lifecycle:
            preStop:           # let the endpoint removal reach every proxy before SIGTERM
              sleep:
                seconds: 5
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            runAsNonRoot: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: tmp
          emptyDir:
            medium: Memory
            sizeLimit: 64Mi
