"""What the API and the worker share: settings, the job model, the job store, the queue, blobs,
metrics, readiness probes and the table of mesh formats. No web framework, no numpy."""
