"""One module per stage; each declares what it reads and how it builds (stages/registry.py
lists them for the pipeline engine)."""
