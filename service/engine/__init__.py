"""The engine's front door: decoding (:mod:`.decode`), one backend's model and detectors
answering bytes or pixels (:mod:`.backend`), and which backends a worker serves
(:mod:`.served`). Free of HTTP: the API, the CLI, evaluation and benchmarks are its clients."""
