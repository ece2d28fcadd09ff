"""The HTTP front end: routes, request/response schemas, dependencies, auth, upload streaming
and framing, errors. It imports ``app.core`` and, of the worker, only the repair schemas."""
