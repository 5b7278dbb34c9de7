"""The HTTP API: FastAPI app factory, routes, schemas, imaging, metrics, drawing."""
