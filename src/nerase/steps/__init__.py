"""The pipeline steps: one module per step, reading files, calling the floors below, writing files."""
