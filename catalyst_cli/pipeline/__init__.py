"""The pipeline engine: jobs, keys, the make-like runner. It knows stages only through the
registry that ``registry.STAGE_REGISTRY`` names, so it never imports what it runs."""
